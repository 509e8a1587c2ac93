"""Frame-level mistake probabilities for a raw video file, from a checkpoint alone.

The checkpoint names its feature extractor (the metadata stored at training),
so the video is cut into the same segments and embedded by the same backbone
(:func:`timid.features.backbones.backbone_from_metadata`); TIMID scores the
segments with the prompt features stored in the checkpoint, crops are
averaged, and every frame takes its segment's probability. A mistake happens
where the probability reaches ``threshold``; its intervals are given in seconds.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from timid.errors import TimidError
from timid.features.segments import SEGMENT_LENGTH
from timid.io import atomic_path, atomic_write_text
from timid.lit import load_checkpoint
from timid.metrics import segments_to_frames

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


def video_fps(path: Path, fallback: float) -> float:
    import cv2

    capture = cv2.VideoCapture(str(path))
    fps = capture.get(cv2.CAP_PROP_FPS) if capture.isOpened() else 0.0
    capture.release()
    return float(fps) if fps and fps > 0 else float(fallback)


def predict_video(video: str | os.PathLike, task: str, ckpt: str | os.PathLike,
                  threshold: float = DEFAULT_THRESHOLD) -> Prediction:
    """Score ``video`` with checkpoint ``ckpt`` trained for ``task``."""
    from timid.features import backbones

    video = Path(video)
    module = load_checkpoint(ckpt)
    trained_for = module.hparams.task
    if task != trained_for:
        raise TimidError(f"{ckpt}: checkpoint trained for task {trained_for!r}, not {task!r}")
    meta = dict(module.hparams.feature_meta or {})
    if not meta.get("backbone"):
        raise TimidError(f"{ckpt}: the checkpoint does not name its feature backbone")
    backbone = backbones.backbone_from_metadata(meta)
    reader = backbone.segment_reader(video)
    features = backbone.extract_video_from(reader)
    probabilities = module.score_video(features)
    length = int(meta.get("segment_length", SEGMENT_LENGTH))
    frames = segments_to_frames(probabilities, reader.n_frames, length)
    fps = video_fps(video, meta.get("fps", 16))
    return Prediction(video, task, fps, frames, threshold,
                      mistake_intervals(frames, fps, threshold))


def write_prediction(prediction: Prediction, out_dir: str | os.PathLike) -> tuple[Path, Path]:
    """``<stem>.probabilities.csv`` (frame, time_s, probability) and ``<stem>.probabilities.png``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    times = np.arange(len(prediction.frame_probabilities)) / prediction.fps
    rows = [f"{i},{t:.4f},{p:.6f}" for i, (t, p) in
            enumerate(zip(times, prediction.frame_probabilities))]
    stem = f"{prediction.video.stem}.probabilities"
    csv_path, png_path = out_dir / f"{stem}.csv", out_dir / f"{stem}.png"
    atomic_write_text(csv_path, "frame,time_s,probability\n" + "\n".join(rows) + "\n")
    fig, ax = plt.subplots(figsize=(8, 2.8))
    ax.plot(times, prediction.frame_probabilities, color="tab:green", label="mistake probability")
    ax.axhline(prediction.threshold, color="grey", ls="--", lw=1, label="threshold")
    for start, stop in prediction.intervals:
        ax.axvspan(start, stop, color="tab:red", alpha=0.15)
    ax.set(xlabel="time (s)", ylabel="probability", ylim=(-0.02, 1.02),
           title=f"{prediction.video.name}: {prediction.task}")
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    with atomic_path(png_path) as tmp:
        fig.savefig(tmp, format="png", dpi=100)
    plt.close(fig)
    return csv_path, png_path
