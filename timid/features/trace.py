"""Perfect perception: segment vectors made from a simulated execution's trace, not its video.

The ``trace`` backbone stands where a video backbone stands (``timid extract --backbone
trace``), so every model trains and tests on it through the same engine, splits and
metrics: the top rung of the signal ladder (:mod:`timid.experiments.signal`). A segment's
vector starts from the share of its frames in which each of :data:`PROPOSITIONS` holds, as
the trace says: ``s`` in ``[0, 1]^5``. It is embedded by a fixed random matrix ``W``
(``5 x 256``, entries ``N(0, 1)``, seed 0) and given Gaussian noise of standard deviation
:data:`NOISE` drawn from a seed of the video's key, so the three views of one execution
carry the same truth under different noise and a model cannot read the shares off one
coordinate: ``x = s W + e``. The trace's frame count must be the video's.
"""

from __future__ import annotations

import os
import zlib
from pathlib import Path

import numpy as np
import torch

from timid.errors import TimidError
from timid.features.backbones import VideoBackbone
from timid.features.segments import SEGMENT_LENGTH, segment_bounds
from timid.io import read_json

#: what a segment's shares are of: some robot at each object, both at once, two robots at one
PROPOSITIONS = ("lion", "ball", "lion&ball", "lion2", "ball2")
DIM = 256
NOISE = 0.5


def embedding(inputs: int = len(PROPOSITIONS)) -> torch.nn.Linear:
    """The fixed random ``W`` (``inputs`` -> :data:`DIM`, entries ``N(0, 1)``, seed 0)."""
    projection = torch.nn.Linear(inputs, DIM, bias=False)
    generator = torch.Generator().manual_seed(0)
    with torch.no_grad():
        projection.weight.copy_(torch.randn(DIM, inputs, generator=generator))
    return projection


def conjoined(names) -> dict[str, tuple[str, ...]]:
    """The conjunctions among ``names`` whose atoms are all among them, with their atoms, in
    the order of ``names`` (``{"lion&ball": ("lion", "ball")}``)."""
    present = set(names)
    return {name: tuple(name.split("&")) for name in names
            if "&" in name and set(name.split("&")) <= present}


def proposition_shares(propositions: list, length: int = SEGMENT_LENGTH,
                       names: tuple[str, ...] = PROPOSITIONS) -> np.ndarray:
    """``(T, len(names))``: per segment, the share of its frames in which each of ``names``
    holds (``a&b``: both; ``propositions``: the trace's list of per-frame proposition names)."""
    held = np.array([[all(part in frame for part in name.split("&")) for name in names]
                     for frame in map(set, propositions)], dtype=np.float64).reshape(-1, len(names))
    return np.stack([held[a:b].mean(axis=0) for a, b in segment_bounds(len(held), length)])


class TraceSegments:
    """The trace of one execution, read as a video's segments are (``n_frames`` once read)."""

    def __init__(self, trace: str | os.PathLike, key: str, length: int = SEGMENT_LENGTH) -> None:
        self.path, self.key, self.length = Path(trace), key, length
        self.n_frames = 0

    def shares(self) -> np.ndarray:
        try:
            propositions = read_json(self.path)["propositions"]
        except FileNotFoundError:
            raise TimidError(f"{self.path}: no trace (the trace backbone reads simulated "
                             "executions' traces)") from None
        except (KeyError, TypeError):
            raise TimidError(f"{self.path}: a trace without per-frame 'propositions'") from None
        self.n_frames = len(propositions)
        if self.n_frames == 0:
            raise TimidError(f"{self.path}: a trace of no frames")
        return proposition_shares(propositions, self.length)


class TraceBackbone(VideoBackbone):
    """Segments from the trace: the shares of :data:`PROPOSITIONS`, randomly embedded, noisy."""

    name = "trace"
    pooling = f"trace-shares-embedded-{DIM}-noise-{NOISE}"

    def _build(self) -> torch.nn.Module:
        return embedding()

    def _weights_path(self) -> Path | None:
        return None

    @property
    def dim(self) -> int:
        return DIM

    def segment_reader(self, path):
        raise TimidError(f"{path}: the trace backbone reads a simulated execution's trace, not "
                         "a video; use a video backbone for videos")

    def embed_segments(self, clips: torch.Tensor) -> torch.Tensor:
        raise TimidError("the trace backbone reads a simulated execution's trace, not frames")

    def job_reader(self, job: dict) -> TraceSegments:
        return TraceSegments(job["trace"], job["key"])

    def extract_video_from(self, reader: TraceSegments) -> np.ndarray:
        shares = torch.from_numpy(reader.shares()).float()
        with torch.inference_mode():
            clean = self.model(shares).numpy()
        noise = np.random.default_rng(zlib.crc32(reader.key.encode())).normal(0.0, NOISE, clean.shape)
        features = (clean + noise).astype(np.float32)
        return features if self.crops == 1 else np.repeat(features[None], self.crops, axis=0)
