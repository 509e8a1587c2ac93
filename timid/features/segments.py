"""Non-overlapping segments of a video and their labels.

A video of ``n`` frames is cut into windows of ``length`` frames (16 in the
paper). The last, partial window is kept when it holds at least half a window
(it is padded by repeating its last frame when features are extracted) and
dropped otherwise. A segment's label is the majority of its frame labels, ties
counting as positive.
"""

from __future__ import annotations

import numpy as np

SEGMENT_LENGTH = 16


def num_segments(n_frames: int, length: int = SEGMENT_LENGTH) -> int:
    """Number of segments of a video with ``n_frames`` frames."""
    if n_frames < 0 or length <= 0:
        raise ValueError(f"n_frames must be >= 0 and length > 0, got {n_frames}, {length}")
    full, rest = divmod(n_frames, length)
    return full + (1 if 2 * rest >= length else 0)


def segment_bounds(n_frames: int, length: int = SEGMENT_LENGTH) -> list[tuple[int, int]]:
    """``[start, stop)`` frame indices of each segment."""
    return [(i * length, min((i + 1) * length, n_frames))
            for i in range(num_segments(n_frames, length))]


def segment_labels(frame_labels: np.ndarray, length: int = SEGMENT_LENGTH) -> np.ndarray:
    """Segment labels (uint8, one per segment) by majority of frame labels, ties positive."""
    frames = np.asarray(frame_labels).astype(np.int64).ravel()
    out = [int(2 * frames[a:b].sum() >= (b - a)) for a, b in segment_bounds(len(frames), length)]
    return np.asarray(out, dtype=np.uint8)
