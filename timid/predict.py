"""The prediction of a video file: frame probabilities, mistake intervals, CSV.

:func:`timid.engine.predict` makes it from a checkpoint; a mistake happens where
the probability reaches ``threshold``; its intervals are given in seconds. The
plot is :func:`timid.viz.scores.plot_prediction`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from timid.data import LoadedVideo
from timid.errors import TimidError
from timid.features.segments import SEGMENT_LENGTH
from timid.io import atomic_write_text

DEFAULT_THRESHOLD = 0.5


@dataclass
class Prediction:
    video: Path
    task: str
    fps: float
    frame_probabilities: np.ndarray  # (n_frames,)
    threshold: float
    intervals: list[tuple[float, float]]  # [start, end) in seconds

    @property
    def has_mistake(self) -> bool:
        return bool(self.intervals)

    def summary(self) -> str:
        if not self.has_mistake:
            return f"{self.video.name}: no {self.task} mistake (max probability " \
                   f"{self.frame_probabilities.max():.2f} < {self.threshold})"
        spans = ", ".join(f"{a:.2f}-{b:.2f} s" for a, b in self.intervals)
        return f"{self.video.name}: {self.task} mistake at {spans}"


def mistake_intervals(frame_probabilities: np.ndarray, fps: float,
                      threshold: float = DEFAULT_THRESHOLD) -> list[tuple[float, float]]:
    """``[start, end)`` seconds of each run of frames with probability >= ``threshold``."""
    above = np.concatenate([[False], np.asarray(frame_probabilities) >= threshold, [False]])
    edges = np.flatnonzero(np.diff(above.astype(np.int8)))
    return [(start / fps, stop / fps) for start, stop in zip(edges[::2], edges[1::2])]


def video_fps(path: Path, fallback: float, given: float | None = None) -> float:
    """``given``, else the rate the video reports (checked: :func:`timid.videoio.capture_fps`),
    else ``fallback``."""
    from timid.videoio import capture_fps, open_video

    if given is not None:
        return float(given)
    capture = open_video(path)
    try:
        return capture_fps(capture, path, path) or float(fallback)
    finally:
        capture.release()


def write_prediction_csv(prediction: Prediction, out_dir: str | os.PathLike) -> Path:
    """``<out_dir>/<stem>.probabilities.csv``: frame, time_s, probability."""
    times = np.arange(len(prediction.frame_probabilities)) / prediction.fps
    rows = [f"{i},{t:.4f},{p:.6f}" for i, (t, p) in
            enumerate(zip(times, prediction.frame_probabilities))]
    path = Path(out_dir) / f"{prediction.video.stem}.probabilities.csv"
    atomic_write_text(path, "frame,time_s,probability\n" + "\n".join(rows) + "\n")
    return path


def video_item(module, video: Path, task: str, ckpt: str | os.PathLike) -> tuple[LoadedVideo, int]:
    """A video file as the item ``module`` (loaded from ``ckpt``) scores, and its frame count.

    A features model: the video is cut into the same segments and embedded by the backbone
    its checkpoint names (:func:`timid.features.backbones.backbone_from_metadata`). A frames
    model reads the file itself.
    """
    from timid.features import backbones
    from timid.videoio import iter_frames, open_video

    meta = module.feature_meta
    length = int(meta.get("segment_length", SEGMENT_LENGTH))
    if module.inputs == "features":
        if not meta.get("backbone"):
            raise TimidError(f"{ckpt}: the checkpoint does not name its feature backbone")
        backbone = backbones.backbone_from_metadata(meta)
        reader = backbone.segment_reader(video)
        features = backbone.extract_video_from(reader)
        n_frames = reader.n_frames
    else:
        capture = open_video(video)
        n_frames = sum(1 for _ in iter_frames(capture))
        capture.release()
        features = None
    return LoadedVideo(video.stem, -1, features, None, video, "", length, task), n_frames
