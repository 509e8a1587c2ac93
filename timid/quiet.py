"""Lightning's own noise kept out of timid's output (the CLI's and the notebooks').

Dropped whenever this module is imported (by :mod:`timid.engine` and
:mod:`timid.features.distributed`, before they build a Trainer, and so in DDP
workers too): Lightning's tips (install litlogger, litmodels) and the
``isinstance(treespec, LeafSpec)`` deprecation that its own ``_pytree`` raises
through torch; neither is about anything the user did. Its start-up notes
(``GPU available: ...``) are dropped within :func:`quiet_lightning`; C banners
(pybullet's) within :func:`silenced_file_descriptors`.
"""

from __future__ import annotations

import ctypes
import logging
import os
import sys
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


@contextmanager
def silenced_file_descriptors():
    """Within, what C code writes to file descriptors 1 and 2 goes nowhere (a notebook's
    kernel shows even those): for banners such as pybullet's, printed when it is imported."""
    for stream in (sys.stdout, sys.stderr):
        stream.flush()
    saved = [os.dup(fd) for fd in (1, 2)]
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        for fd in (1, 2):
            os.dup2(null, fd)
        yield
    finally:
        ctypes.CDLL(None).fflush(None)  # C's buffered output goes to /dev/null, not to later output
        for fd, copy in zip((1, 2), saved):
            os.dup2(copy, fd)
            os.close(copy)
        os.close(null)


drop_lightning_noise()
