"""Lightning's own noise kept out of timid's output (the CLI's and the notebooks').

Dropped whenever this module is imported (by :mod:`timid.engine` and
:mod:`timid.features.distributed`, before they build a Trainer, and so in DDP
workers too): Lightning's tips (install litlogger, litmodels) and the
``isinstance(treespec, LeafSpec)`` deprecation that its own ``_pytree`` raises
through torch; neither is about anything the user did. Its start-up notes
(``GPU available: ...``) are dropped within :func:`quiet_lightning`.
"""

from __future__ import annotations

import logging
import warnings
from contextlib import contextmanager

NOTES_LOGGER = "lightning.pytorch.utilities.rank_zero"  # where Lightning logs its notes and tips
TIP = "💡 Tip"
PYTREE_DEPRECATION = r".*isinstance\(treespec, LeafSpec\)"


class DropTips(logging.Filter):
    """Drops the log records that are Lightning's tips."""

    def filter(self, record: logging.LogRecord) -> bool:
        return not str(record.msg).startswith(TIP)


def drop_lightning_noise() -> None:
    """Install the tip filter and the pytree warning filter (once; calling again changes nothing)."""
    logger = logging.getLogger(NOTES_LOGGER)
    if not any(isinstance(f, DropTips) for f in logger.filters):
        logger.addFilter(DropTips())
    warnings.filterwarnings("ignore", message=PYTREE_DEPRECATION, category=FutureWarning)


@contextmanager
def quiet_lightning(enabled: bool = True):
    """Within, Lightning's start-up notes are dropped too (``enabled``; with ``False`` a no-op)."""
    if not enabled:
        yield
        return
    logger = logging.getLogger(NOTES_LOGGER)
    level = logger.level
    logger.setLevel(logging.WARNING)
    try:
        yield
    finally:
        logger.setLevel(level)


drop_lightning_noise()
