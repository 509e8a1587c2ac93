"""Frame sources for the monitor: a video file, a camera index, or raw frames on a stream.

Each source is an iterable of decoded BGR ``(H, W, 3)`` uint8 frames (OpenCV's
convention) with a ``name``, the ``fps`` it reports (``None`` when unknown) and
``close()``. ``-`` reads raw frames of a given size from stdin, ``rgb24`` (what
``ffmpeg -f rawvideo -pix_fmt rgb24`` writes) or ``bgr24``; a stream that ends
inside a frame is a :class:`SourceError`.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from typing import BinaryIO

import cv2
import numpy as np

from timid.errors import TimidError
from timid.videoio import capture_fps, iter_frames, open_video

PIXEL_FORMATS = ("rgb24", "bgr24")
MAX_SIDE = 16384  # pixels: the largest frames a video codec makes


class SourceError(TimidError):
    """A source that cannot be opened or breaks mid-stream: the message names it."""


class CaptureSource:
    """Frames of an opened OpenCV capture (a file or a camera)."""

    def __init__(self, capture, name: str, fps: float | None = None, path=None) -> None:
        self.capture, self.name = capture, name
        try:
            self.fps = fps or capture_fps(capture, name, path)
        except TimidError:
            capture.release()
            raise

    def __iter__(self) -> Iterator[np.ndarray]:
        return iter_frames(self.capture)

    def close(self) -> None:
        self.capture.release()


class RawFrameSource:
    """Raw ``width x height`` frames of 3 bytes per pixel read from a binary stream."""

    def __init__(self, stream: BinaryIO, width: int, height: int, fps: float | None = None,
                 pixel_format: str = "rgb24", name: str = "stdin") -> None:
        if width < 1 or height < 1:
            raise SourceError(f"{name}: frame size must be positive, got {width}x{height}")
        if pixel_format not in PIXEL_FORMATS:
            raise SourceError(f"{name}: pixel format {pixel_format!r} is not one of "
                              f"{', '.join(PIXEL_FORMATS)}")
        self.stream, self.width, self.height = stream, width, height
        self.fps, self.pixel_format, self.name = fps, pixel_format, name

    def __iter__(self) -> Iterator[np.ndarray]:
        size = self.width * self.height * 3
        while True:
            data = _read_exactly(self.stream, size)
            if not data:
                return
            if len(data) < size:
                raise SourceError(f"{self.name}: the stream ended inside a frame "
                                  f"({len(data)} of {size} bytes of a {self.width}x{self.height} "
                                  f"{self.pixel_format} frame)")
            frame = np.frombuffer(data, dtype=np.uint8).reshape(self.height, self.width, 3)
            yield np.ascontiguousarray(frame[..., ::-1]) if self.pixel_format == "rgb24" \
                else frame.copy()

    def close(self) -> None:
        """The stream belongs to the caller (stdin); nothing to release."""


def _read_exactly(stream: BinaryIO, size: int) -> bytes:
    """Up to ``size`` bytes; fewer only at the end of the stream."""
    chunks, got = [], 0
    while got < size:
        chunk = stream.read(size - got)
        if not chunk:
            break
        chunks.append(chunk)
        got += len(chunk)
    return b"".join(chunks)


def parse_size(text: str) -> tuple[int, int]:
    """``"WxH"`` -> ``(W, H)``."""
    try:
        width, height = (int(part) for part in text.lower().split("x"))
    except ValueError:
        raise SourceError(f"frame size {text!r} is not WIDTHxHEIGHT (e.g. 224x224)") from None
    if max(width, height) > MAX_SIDE:  # before a frame's buffer is allocated
        raise SourceError(f"--size {text}: frames larger than {MAX_SIDE}x{MAX_SIDE} are not "
                          "video frames")
    return width, height


def open_source(spec: str, *, fps: float | None = None, size: str | None = None,
                pixel_format: str = "rgb24", stdin: BinaryIO | None = None,
                capture_factory: Callable[[int], object] | None = None):
    """The source ``spec`` names: ``-`` (raw frames on stdin, needs ``size``), a camera index, a file."""
    if spec == "-":
        if size is None:
            raise SourceError("stdin: raw frames need their size (--size WIDTHxHEIGHT)")
        width, height = parse_size(size)
        return RawFrameSource(stdin or sys.stdin.buffer, width, height, fps, pixel_format)
    if spec.isdigit():
        capture = (capture_factory or cv2.VideoCapture)(int(spec))
        if not capture.isOpened():
            capture.release()
            raise SourceError(f"camera {spec}: cannot be opened (no such device?)")
        return CaptureSource(capture, f"camera {spec}", fps)
    return CaptureSource(open_video(spec), spec, fps, spec)
