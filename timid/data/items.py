"""Video items: what a model scores, whichever source a video comes from.

Every item follows :class:`VideoItem`: ``key``, ``label`` (video level), ``domain``,
``segment_length``, ``video_path`` (the video file, ``None`` where there is none), ``task``
(the task whose rule the label is about; ``""`` when the model's own), ``load_features() ->
(C, T, D)`` float32 (C crops, 1 when the cache holds ``(T, D)``) and ``load_frame_labels() ->
(n_frames,) | None``. A model that reads features and one that reads frames use the same
items. Three kinds: :class:`ManifestVideo` (a generated dataset's video), :class:`ReleaseItem`
(the authors' release) and :class:`LoadedVideo` (one held in memory).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from timid.checks import load_labels
from timid.errors import TimidError
from timid.features.cache import check_features, read_features
from timid.features.segments import SEGMENT_LENGTH, num_segments


class VideoItem(Protocol):
    """What every video item has (see the module docstring)."""

    key: str
    label: int
    domain: str
    segment_length: int
    video_path: Path | None
    task: str

    def load_features(self) -> np.ndarray: ...

    def load_frame_labels(self) -> np.ndarray | None: ...


@dataclass(frozen=True)
class ManifestVideo:
    """One (episode, view) video of a generated dataset."""

    key: str
    label: int
    domain: str
    feature_file: Path
    labels_file: Path
    segment_length: int = SEGMENT_LENGTH
    video_path: Path | None = None
    n_frames: int | None = None  # the manifest's; the frame labels must have as many
    task: str = ""  # the task whose rule the label is about (its prompts are the model's)

    def load_features(self) -> np.ndarray:
        features = read_features(self.feature_file)
        labels = self.load_frame_labels()
        expected = num_segments(len(labels), self.segment_length)
        if features.shape[1] != expected:
            raise TimidError(f"{self.feature_file}: {features.shape[1]} segments but its labels "
                             f"{self.labels_file} have {len(labels)} frames ({expected} segments "
                             f"of {self.segment_length}): features and labels of different lengths")
        return features

    def load_frame_labels(self) -> np.ndarray:
        return load_labels(self.labels_file, self.n_frames)


@dataclass(frozen=True)
class ReleaseItem:
    """A video of the authors' release, adapted from :class:`timid.release.ReleaseVideo`."""

    video: Any
    domain: str = "sim"
    segment_length: int = SEGMENT_LENGTH
    video_path: Path | None = None  # the release ships features only
    task: str = ""

    @property
    def key(self) -> str:
        return str(self.video.id)

    @property
    def label(self) -> int:
        return int(self.video.label)

    def load_features(self) -> np.ndarray:
        return check_features(self.video.load_features(), f"release video {self.key}")

    def load_frame_labels(self) -> np.ndarray | None:
        labels = self.video.frame_labels
        return None if labels is None else np.asarray(labels).astype(np.uint8).ravel()


@dataclass(frozen=True)
class LoadedVideo:
    """A video item held in memory: preloaded features (timing), or a bare video file (predict)."""

    key: str
    label: int
    features: np.ndarray | None = None
    frame_labels: np.ndarray | None = None
    video_path: Path | None = None
    domain: str = ""
    segment_length: int = SEGMENT_LENGTH
    task: str = ""

    @classmethod
    def of(cls, item) -> LoadedVideo:
        """``item`` with its features and frame labels read once."""
        return cls(item.key, item.label, item.load_features(), item.load_frame_labels(),
                   item.video_path, item.domain, item.segment_length, item.task)

    def load_features(self) -> np.ndarray:
        if self.features is None:
            raise TimidError(f"video {self.key}: no features were extracted for it")
        return self.features

    def load_frame_labels(self) -> np.ndarray | None:
        return self.frame_labels
