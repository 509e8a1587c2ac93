"""Segment vectors from a stream of frames, each ready the moment its segment completes.

The windows, sampled frames and vectors are those of the offline cache
(:class:`timid.features.video.SegmentReader`, the backbone's pooling): 16-frame
windows, ``frames_per_segment`` frames sampled at the centres of equal parts,
a last partial window kept when it holds at least half a segment (its missing
samples repeat its last frame). With a frame backbone each sampled frame is
embedded as it arrives, so completing a segment costs only what its last
samples still need; other backbones embed the window's clip on completion.
Nothing is kept of a finished window.
"""

from __future__ import annotations

import numpy as np
import torch

from timid.features.backbones import FrameBackbone, VideoBackbone
from timid.features.crops import decode_size
from timid.features.segments import SEGMENT_LENGTH
from timid.features.video import prepare_frame, sample_indices


class SegmentEncoder:
    """``push(frame)`` -> the segment's vector when that frame completes it, else ``None``.

    Vectors are ``(D,)``, or ``(C, D)`` with C crops, as one step of the cache's
    ``(T, D)`` / ``(C, T, D)`` arrays.
    """

    def __init__(self, backbone: VideoBackbone, length: int = SEGMENT_LENGTH) -> None:
        self.backbone, self.length = backbone, length
        self.offsets = [int(o) for o in sample_indices(backbone.frames_per_segment, length)]
        self.size = decode_size(backbone.input_size, backbone.crops)
        self.per_frame = isinstance(backbone, FrameBackbone)
        self._start_window()

    def _start_window(self) -> None:
        self.count = 0
        self.samples: dict[int, object] = {}  # offset -> embedding (C, 1, d) or RGB frame
        self.last: np.ndarray | None = None

    def push(self, frame: np.ndarray) -> np.ndarray | None:
        position = self.count
        self.count += 1
        self.last = prepare_frame(frame, self.size)
        if position in self.offsets:
            self.samples[position] = self._sample(self.last)
        return self._complete() if self.count == self.length else None

    def finish(self) -> np.ndarray | None:
        """The last, partial window's vector if it holds at least half a segment."""
        vector = self._complete() if self.count and 2 * self.count >= self.length else None
        self._start_window()
        return vector

    def _sample(self, rgb: np.ndarray):
        return self.backbone.embed_images(rgb[None]) if self.per_frame else rgb

    def _complete(self) -> np.ndarray:
        missing = [o for o in self.offsets if o not in self.samples]
        if missing:  # a partial window: samples past its end repeat its last frame
            last = self._sample(self.last)
            self.samples.update({o: last for o in missing})
        picked = [self.samples[o] for o in self.offsets]
        if self.per_frame:
            vector = self.backbone.pool_segment(torch.cat(picked, dim=1)).numpy()  # (C, D)
        else:
            vector = self.backbone.embed_batch(np.stack(picked)[None])[:, 0]
        self._start_window()
        return vector[0] if self.backbone.crops == 1 else vector
