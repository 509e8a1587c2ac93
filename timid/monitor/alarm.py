"""The alarm: a threshold with hysteresis, its choice on validation videos, and its timing.

The alarm rises when ``rise`` consecutive segments reach ``threshold`` and
clears only after ``fall`` consecutive segments below ``threshold - hysteresis``,
so one noisy segment neither raises (with ``rise > 1``) nor clears it.
:func:`choose_threshold` picks the threshold that best separates validation
videos by whether the alarm fires (Youden's J: share of mistake videos alarmed
minus share of normal videos alarmed). :func:`onset_statistics` measures, on
labelled videos, when the alarm first fires against the ground-truth onset
(the first segment whose frame-label majority is a mistake).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from timid.features.segments import SEGMENT_LENGTH, segment_labels

DEFAULT_THRESHOLD = 0.5
#: The alarm of a checkpoint that stores none; hysteresis, rise and fall are also the defaults
#: with which a threshold is chosen on validation.
DEFAULT_SETTINGS = {"threshold": DEFAULT_THRESHOLD, "hysteresis": 0.1, "rise": 1, "fall": 2}
THRESHOLD_GRID = np.round(np.arange(0.01, 1.0, 0.01), 2)


@dataclass
class Alarm:
    """State machine over per-segment probabilities; :meth:`update` says when it changes."""

    threshold: float = DEFAULT_THRESHOLD
    hysteresis: float = 0.1
    rise: int = 1
    fall: int = 2
    active: bool = field(default=False, init=False)
    _run: int = field(default=0, init=False, repr=False)

    def __post_init__(self) -> None:
        if not 0.0 < self.threshold <= 1.0:
            raise ValueError(f"alarm threshold must be in (0, 1], got {self.threshold}")
        if self.hysteresis < 0 or self.rise < 1 or self.fall < 1:
            raise ValueError(f"hysteresis must be >= 0 and rise, fall >= 1, got "
                             f"{self.hysteresis}, {self.rise}, {self.fall}")

    def update(self, probability: float) -> str | None:
        """Feed one segment; ``"raised"`` or ``"cleared"`` when the state changes, else ``None``."""
        crossing = probability < self.threshold - self.hysteresis if self.active \
            else probability >= self.threshold
        self._run = self._run + 1 if crossing else 0
        if self._run < (self.fall if self.active else self.rise):
            return None
        self.active, self._run = not self.active, 0
        return "raised" if self.active else "cleared"

    def first_alarm(self, probabilities) -> int | None:
        """Index of the segment at which a fresh copy of this alarm first rises."""
        fresh = Alarm(self.threshold, self.hysteresis, self.rise, self.fall)
        for index, probability in enumerate(probabilities):
            if fresh.update(float(probability)) == "raised":
                return index
        return None


def choose_threshold(videos: list[tuple[int, np.ndarray]], *, hysteresis: float = 0.1,
                     rise: int = 1, fall: int = 2) -> float:
    """The grid threshold with the best Youden's J on ``(label, probabilities)`` videos.

    Ties go to the median of the tied thresholds (the middle of the best interval).
    """
    labels = np.array([label for label, _ in videos])
    if not (labels == 1).any() or not (labels == 0).any():
        raise ValueError("choosing a threshold needs normal and mistake videos")
    scores = []
    for threshold in THRESHOLD_GRID:
        alarm = Alarm(float(threshold), hysteresis, rise, fall)
        fired = np.array([alarm.first_alarm(p) is not None for _, p in videos])
        scores.append(fired[labels == 1].mean() - fired[labels == 0].mean())
    best = np.flatnonzero(np.isclose(scores, max(scores)))
    return float(THRESHOLD_GRID[best[len(best) // 2]])


def onset(frame_labels, length: int = SEGMENT_LENGTH) -> int | None:
    """The ground-truth onset: the first segment whose frame-label majority is a mistake."""
    positive = np.flatnonzero(segment_labels(frame_labels, length))
    return int(positive[0]) if len(positive) else None


def onset_statistics(videos: list[tuple[int, np.ndarray, np.ndarray]], alarm: Alarm, fps: float,
                     length: int = SEGMENT_LENGTH) -> dict[str, float | int | None]:
    """Alarm timing on ``(label, segment probabilities, frame labels)`` videos.

    ``within_one``: share of mistake videos whose first alarm is within one segment
    of the onset; delays (first alarm - onset, negative when early) over the
    mistake videos that were alarmed; ``false_alarm_rate``: share of normal videos
    with any alarm.
    """
    delays, missed, mistakes, false_alarms, normals = [], 0, 0, 0, 0
    for label, probabilities, frame_labels in videos:
        first = alarm.first_alarm(probabilities)
        if not label:
            normals += 1
            false_alarms += first is not None
            continue
        start = onset(frame_labels, length)
        if start is None:
            continue
        mistakes += 1
        if first is None:
            missed += 1
        else:
            delays.append(first - start)
    delays_arr = np.asarray(delays, dtype=float)
    median = float(np.median(delays_arr)) if len(delays) else None
    return {
        "mistake_videos": mistakes, "normal_videos": normals, "missed": missed,
        "within_one": float((np.abs(delays_arr) <= 1).sum() / mistakes) if mistakes else None,
        "early": int((delays_arr < -1).sum()),
        "median_delay_segments": median,
        "median_delay_seconds": None if median is None else median * length / fps,
        "false_alarm_rate": false_alarms / normals if normals else None,
    }
