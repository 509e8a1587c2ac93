"""The monitor's alarm chosen on labelled validation videos and stored in the checkpoint.

Each video is scored as the monitor scores it live: every segment from its past
and present alone (:meth:`timid.models.base.MistakeModel.score_causal`, equal to
the online stream on the same features, tested), so a split is scored from its
cached features without decoding the videos again. The threshold is the one of
:func:`timid.monitor.alarm.choose_threshold` (best Youden's J of video alarms)
with the default hysteresis, rise and fall.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from timid.checkpointing import AtomicCheckpointIO
from timid.models.base import ALARM_KEY
from timid.monitor.alarm import DEFAULT_SETTINGS, choose_threshold

RULE = "the grid threshold with the best Youden's J of video alarms (causal scores)"


def causal_scores(module, items: list) -> list[np.ndarray]:
    """Each item's causal segment probabilities (:meth:`~MistakeModel.score_causal`)."""
    return [module.score_causal(item) for item in items]


def choose_alarm(module, validation: list) -> dict[str, Any] | None:
    """The alarm settings chosen on ``validation`` items, as stored in a checkpoint; ``None``
    when the split lacks normal or mistake videos (nothing to separate)."""
    labels = {int(item.label) for item in validation}
    if labels != {0, 1}:
        return None
    videos = list(zip((int(item.label) for item in validation), causal_scores(module, validation)))
    shape = {k: v for k, v in DEFAULT_SETTINGS.items() if k != "threshold"}
    return {"threshold": choose_threshold(videos, **shape), **shape, "chosen_on": "validation",
            "rule": RULE, "videos": len(videos)}


def store_alarm(path: str | os.PathLike, settings: dict[str, Any]) -> None:
    """Write ``settings`` into the checkpoint file at ``path`` (atomically)."""
    io = AtomicCheckpointIO()
    checkpoint = io.load_checkpoint(path)
    checkpoint[ALARM_KEY] = settings
    io.save_checkpoint(checkpoint, path)
