"""Opening a video file with OpenCV and decoding it frame by frame, with errors naming the file.

A frame rate a capture reports is checked (:func:`capture_fps`): one outside
:data:`FPS_RANGE`, or the 25 fps FFmpeg substitutes for an AVI whose headers
declare none (read here, as OpenCV cannot tell it from a true 25), is an error
naming ``--fps``, the option that gives the right one.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np

from timid.errors import TimidError

FPS_RANGE = (1.0, 240.0)  # frames per second a real camera records


class VideoError(TimidError):
    """A video that cannot be read or is too short: the message names the file."""


def avi_declares_no_rate(path: str | os.PathLike) -> bool:
    """Whether ``path`` is an AVI whose main and video stream headers give no frame rate."""
    with open(path, "rb") as handle:
        head = handle.read(1 << 16)
    if head[:4] != b"RIFF" or head[8:12] != b"AVI ":
        return False
    main = head.find(b"avih")
    stream = head.find(b"strh")
    while stream >= 0 and head[stream + 8:stream + 12] != b"vids":
        stream = head.find(b"strh", stream + 4)
    if main < 0 or stream < 0:
        return False
    period, scale, rate = (int.from_bytes(head[at:at + 4], "little")
                           for at in (main + 8, stream + 28, stream + 32))
    return period == 0 and 0 in (scale, rate)  # FFmpeg's avi demuxer then assumes 25 fps


def capture_fps(capture: cv2.VideoCapture, source: str | os.PathLike,
                path: str | os.PathLike | None = None) -> float | None:
    """The frame rate ``capture`` (of the file ``path``, if any) reports, ``None`` when it
    reports none; an implausible one is a :class:`VideoError` naming ``source`` and ``--fps``."""
    reported = float(capture.get(cv2.CAP_PROP_FPS))
    if path is not None and avi_declares_no_rate(path):
        raise VideoError(f"{source}: the container declares no frame rate (OpenCV guesses "
                         f"{reported:g} fps); pass --fps with the right one")
    if not reported > 0:
        return None
    if not FPS_RANGE[0] <= reported <= FPS_RANGE[1]:
        raise VideoError(f"{source}: frame rate {reported:g} fps is implausible (outside "
                         f"{FPS_RANGE[0]:g}-{FPS_RANGE[1]:g}); pass --fps with the right one")
    return reported


def open_video(path: str | os.PathLike) -> cv2.VideoCapture:
    """An opened capture; a missing, empty or unreadable file is a :class:`VideoError`."""
    path = Path(path)
    if not path.exists():
        raise VideoError(f"{path}: video not found")
    if path.stat().st_size == 0:
        raise VideoError(f"{path}: empty file")
    capture = cv2.VideoCapture(str(path))
    if not capture.isOpened():
        capture.release()
        raise VideoError(f"{path}: not a readable video (OpenCV could not open it)")
    return capture


def iter_frames(capture: cv2.VideoCapture) -> Iterator[np.ndarray]:
    """The decoded frames (BGR, as OpenCV gives them) until the stream ends."""
    while True:
        ok, frame = capture.read()
        if not ok:
            return
        yield frame
