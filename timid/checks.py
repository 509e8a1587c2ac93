"""Checks of every file the pipeline reads; each failure is a :class:`TimidError` naming the file.

The ``check_*`` and ``load_*`` functions test one file (an array, frame labels,
a feature array and its metadata, a video) and raise at the first problem;
:func:`verify_dataset` runs them over a generated dataset against its manifest
(checksums, frame counts, label length and values) and collects one
:class:`Problem` per bad file instead of stopping. The feature cache's format and its
checks are :mod:`timid.features.format`; its side of the verification is
:func:`timid.features.cache.verify_features`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import NoReturn

import numpy as np

from timid import paths
from timid.errors import TimidError
from timid.io import read_json, sha256_file
from timid.manifest import Manifest, load_manifest


class BadFile(TimidError):
    """A file that fails a check; ``path`` is the file, the message names it too."""

    def __init__(self, path: str | os.PathLike, problem: str) -> None:
        super().__init__(f"{path}: {problem}")
        self.path = Path(path)


@dataclass(frozen=True)
class Problem:
    """One bad file: its path, the one-line error naming it, and the episode it belongs to."""

    path: Path
    error: str
    episode: str | None = None

    def __str__(self) -> str:
        return self.error


def fail(path: str | os.PathLike, problem: str) -> NoReturn:
    raise BadFile(path, problem)


def load_npy(path: str | os.PathLike) -> np.ndarray:
    """A ``.npy`` array (no pickles); a missing, truncated or foreign file names the file."""
    try:
        return np.load(path, allow_pickle=False)
    except FileNotFoundError:
        fail(path, "file not found")
    except (ValueError, EOFError) as err:
        fail(path, f"not a readable .npy array ({str(err).splitlines()[0]})")


def check_labels(labels: np.ndarray, path: str | os.PathLike,
                 n_frames: int | None = None) -> np.ndarray:
    """Frame labels as uint8 ``(n_frames,)``: 1-D, integer, every value 0 or 1, the right length."""
    labels = np.asarray(labels)
    if labels.ndim != 1:
        fail(path, f"frame labels must be 1-D (n_frames,), got shape {labels.shape}")
    if labels.dtype.kind not in "biu":
        fail(path, f"frame labels must be integers 0 or 1, got dtype {labels.dtype}")
    values = np.unique(labels)
    foreign = values[(values != 0) & (values != 1)]
    if foreign.size:
        fail(path, f"frame labels must be 0 or 1, found {foreign[:5].tolist()}")
    if n_frames is not None and len(labels) != n_frames:
        fail(path, f"{len(labels)} frame labels, but the video has {n_frames} frames")
    return labels.astype(np.uint8)


def load_labels(path: str | os.PathLike, n_frames: int | None = None) -> np.ndarray:
    return check_labels(load_npy(path), path, n_frames)


def _video_property(path: str | os.PathLike, *names: str) -> list[int]:
    """Properties from the container's header (no decoding), e.g. ``FRAME_COUNT``."""
    import cv2

    from timid.videoio import open_video

    capture = open_video(path)
    try:
        return [int(capture.get(getattr(cv2, f"CAP_PROP_{name}"))) for name in names]
    finally:
        capture.release()


def video_size(path: str | os.PathLike) -> tuple[int, int]:
    """``(width, height)`` of a video's frames."""
    width, height = _video_property(path, "FRAME_WIDTH", "FRAME_HEIGHT")
    return width, height


def check_video(path: str | os.PathLike, n_frames: int) -> None:
    """A video that opens and holds ``n_frames`` frames."""
    (count,) = _video_property(path, "FRAME_COUNT")
    if count != n_frames:
        fail(path, f"{count} frames, the manifest says {n_frames}")


def check_trace(path: str | os.PathLike, n_frames: int) -> None:
    try:
        trace = read_json(path)
    except ValueError as err:
        raise BadFile(path, str(err).split(": ", 1)[1]) from None
    if not isinstance(trace, dict) or trace.get("n_frames") != n_frames:
        found = trace.get("n_frames") if isinstance(trace, dict) else None
        fail(path, f"trace of {found} frames, the manifest says {n_frames}")


def dataset_manifest(dataset: str, root=None) -> Manifest:
    """The manifest, every way of it being unreadable a :class:`TimidError`."""
    try:
        return load_manifest(dataset, root)
    except (ValueError, FileNotFoundError) as err:
        raise TimidError(str(err)) from None


def verify_dataset(manifest: Manifest, root=None) -> list[Problem]:
    """Every bad file of a generated dataset: missing, changed since the manifest, inconsistent."""
    base = paths.dataset_dir(manifest.name, root)
    problems = []
    for ep in manifest.episodes:
        checks = [(paths.labels_path(manifest.name, ep.id, root), load_labels),
                  (paths.trace_path(manifest.name, ep.id, root), check_trace)]
        checks += [(paths.video_path(manifest.name, ep.id, view, root), check_video)
                   for view in ep.views]
        for path, check in checks:
            rel = path.relative_to(base).as_posix()
            try:
                if not path.is_file():
                    fail(path, "file not found")
                check(path, ep.n_frames)
                if not manifest.files:  # a manifest without checksums: nothing to compare
                    continue
                if rel not in manifest.files:
                    fail(path, "not among the manifest's checksums")
                if sha256_file(path) != manifest.files[rel]:
                    fail(path, "sha256 differs from the manifest")
            except TimidError as err:  # a BadFile, or a VideoError naming the video
                problems.append(Problem(getattr(err, "path", path), str(err), ep.id))
    return problems
