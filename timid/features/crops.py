"""Spatial crops of segment frames: one view, or the ten-crop protocol of I3D features.

With ``crops == 1`` the whole (square) frame is the view. With 5 or 10 crops the
frame is first resized to ``input_size * 8 / 7`` (256 for 224, as in the
ten-crop protocol the paper's I3D features follow) and cut in the order of
torchvision's ``TenCrop``: top-left, top-right, bottom-left, bottom-right,
centre, then the same five of the horizontally flipped frame.
"""

from __future__ import annotations

import numpy as np

CROP_COUNTS = (1, 5, 10)


def check_crops(crops: int) -> int:
    if crops not in CROP_COUNTS:
        raise ValueError(f"crops must be one of {CROP_COUNTS}, got {crops}")
    return crops


def decode_size(input_size: int, crops: int) -> int:
    """Side the frames are decoded at before cropping."""
    return input_size if check_crops(crops) == 1 else round(input_size * 8 / 7)


def _five(frames: np.ndarray, size: int) -> list[np.ndarray]:
    height, width = frames.shape[-3:-1]
    top, left = (height - size) // 2, (width - size) // 2
    corners = [(0, 0), (0, width - size), (height - size, 0), (height - size, width - size),
               (top, left)]
    return [frames[..., y:y + size, x:x + size, :] for y, x in corners]


def crop_views(frames: np.ndarray, crops: int, size: int) -> np.ndarray:
    """``(..., H, W, 3)`` frames -> ``(crops, ..., size, size, 3)`` views."""
    if check_crops(crops) == 1:
        return frames[None]
    views = _five(frames, size)
    if crops == 10:
        views += _five(frames[..., ::-1, :], size)
    return np.stack(views)
