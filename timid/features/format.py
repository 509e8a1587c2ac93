"""The feature cache's format: a float32 array per video and the JSON beside it, and their checks.

A video's features are ``(T, D)`` (one crop) or ``(C, T, D)`` float32 under
:func:`timid.paths.feature_path`; the JSON of the same stem holds the backbone's metadata
(what determines the numbers, :meth:`timid.features.backbones.VideoBackbone.metadata`)
and the video's fields (:data:`VIDEO_FIELDS`). Each failure is a
:class:`timid.checks.BadFile` naming the file.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from timid import paths
from timid.checks import BadFile, fail, load_npy
from timid.features.segments import SEGMENT_LENGTH, num_segments
from timid.io import read_json

# Fields of a feature cache's JSON that describe the video, not the backbone's settings.
VIDEO_FIELDS = ("dataset", "episode", "view", "fps", "n_frames", "T", "video_sha256")


class OtherSettings(BadFile):
    """A feature cache entry that is sound but was made with other settings than requested."""


def check_features(array: np.ndarray, path: str | os.PathLike, *, dim: int | None = None,
                   n_segments: int | None = None, exact_dtype: bool = False) -> np.ndarray:
    """``(T, D)`` or ``(C, T, D)`` finite float features as float32 ``(C, T, D)``.

    ``dim`` and ``n_segments`` are the expected D and T; ``exact_dtype`` demands
    float32 as stored (the cache writes nothing else).
    """
    array = np.asarray(array)
    if array.ndim == 2:
        array = array[None]
    if array.ndim != 3 or 0 in array.shape:
        fail(path, f"features must be (T, D) or (C, T, D) with T, D > 0, got shape {array.shape}")
    if array.dtype.kind != "f" or (exact_dtype and array.dtype != np.float32):
        fail(path, f"features must be {'float32' if exact_dtype else 'floats'}, "
                   f"got dtype {array.dtype}")
    if dim is not None and array.shape[-1] != dim:
        fail(path, f"feature dimension {array.shape[-1]}, expected {dim}")
    if n_segments is not None and array.shape[1] != n_segments:
        fail(path, f"{array.shape[1]} segments, expected {n_segments} for the video's frames")
    if not np.isfinite(array).all():
        fail(path, "features contain NaN or infinite values")
    return array.astype(np.float32, copy=False)


def backbone_part(meta: dict[str, Any]) -> dict[str, Any]:
    """The settings of a feature JSON (what determines the numbers), without the video's fields."""
    return {k: v for k, v in meta.items() if k not in VIDEO_FIELDS}


def load_feature_metadata(path: str | os.PathLike) -> dict[str, Any]:
    """The JSON beside a feature array: an object with at least the backbone, T and dim."""
    try:
        meta = read_json(path)
    except (ValueError, FileNotFoundError) as err:
        raise BadFile(path, str(err).split(": ", 1)[1]) from None
    if not isinstance(meta, dict):
        fail(path, f"feature metadata must be a JSON object, got {type(meta).__name__}")
    for name, kind in (("backbone", str), ("T", int), ("dim", int)):
        if not isinstance(meta.get(name), kind):
            fail(path, f"feature metadata field {name!r} missing or not {kind.__name__}")
    return meta


def check_feature_entry(array_path: str | os.PathLike, request: dict[str, Any] | None = None,
                        n_frames: int | None = None,
                        video_sha256: str | None = None) -> np.ndarray:
    """A cached feature array checked against its JSON, the request and its video.

    Raises :class:`OtherSettings` when the JSON is sound but its settings differ
    from ``request`` (a backbone metadata dict), :class:`TimidError` for any
    other problem: a missing, unreadable or inconsistent array or JSON, a frame
    count other than ``n_frames``, a video whose sha256 is no longer ``video_sha256``.
    """
    array_path = Path(array_path)
    meta_path = paths.metadata_path(array_path)
    if not array_path.is_file():
        fail(array_path, "no features")
    meta = load_feature_metadata(meta_path)
    if request is not None:
        cached = backbone_part(meta)
        diffs = [f"{k}: cached {cached.get(k)!r}, requested {request.get(k)!r}"
                 for k in sorted(set(cached) | set(request)) if cached.get(k) != request.get(k)]
        if diffs:
            raise OtherSettings(array_path, f"cached features disagree with the request "
                                            f"({'; '.join(diffs)})")
    if n_frames is not None and meta.get("n_frames") != n_frames:
        fail(meta_path, f"made from {meta.get('n_frames')} frames, the video has {n_frames}")
    if video_sha256 is not None and meta.get("video_sha256") != video_sha256:
        fail(meta_path, "made from another version of the video (sha256 differs)")
    length = int(meta.get("segment_length", SEGMENT_LENGTH))
    if "n_frames" in meta and meta["T"] != num_segments(int(meta["n_frames"]), length):
        fail(meta_path, f"T = {meta['T']} does not fit {meta['n_frames']} frames "
                        f"in segments of {length}")
    array = load_npy(array_path)
    crops = int(meta.get("crops", 1))
    if (array.ndim == 3) != (crops != 1) or (array.ndim == 3 and array.shape[0] != crops):
        fail(array_path, f"shape {array.shape} does not match the {crops} crop(s) of its JSON")
    return check_features(array, array_path, dim=meta["dim"], n_segments=meta["T"],
                          exact_dtype=True)
