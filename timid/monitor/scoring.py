"""Per-segment mistake probabilities from the past and present only: the two modes of the monitor.

:class:`CausalScorer` (``causal``, the default) feeds the model's own causal mode
one segment at a time (TIMID: the causal attention row over the past's cached
keys and values, ``O(t)`` a segment). :class:`PrefixScorer` (``prefix``) re-runs
the whole model on the prefix seen so far and keeps its newest segment, which any
model can do, at a cost that grows with the square of the prefix. For TIMID with
its per-step LayerNorm the two give the same probabilities (tested); the
benchmarks measure their speed.
"""

from __future__ import annotations

import numpy as np

from timid.errors import TimidError


class CausalScorer:
    """The model's causal mode; ``push`` returns the new segment's probability."""

    name = "causal"

    def __init__(self, module, task: str = "") -> None:
        self.stream = module.causal_stream(task)
        if self.stream is None:
            raise TimidError(f"model {module.name!r} has no causal mode; use --mode prefix")

    def push(self, vector: np.ndarray) -> float:
        return float(self.stream.push(vector))


class PrefixScorer:
    """The full model on segments ``0..t``; ``push`` returns segment ``t``'s probability."""

    name = "prefix"

    def __init__(self, module, task: str = "") -> None:
        self.module, self.task = module, task
        self.vectors: list[np.ndarray] = []

    def push(self, vector: np.ndarray) -> float:
        from timid.data import LoadedVideo  # not at import: the CLI's --help loads no torch

        self.vectors.append(np.asarray(vector, dtype=np.float32))
        prefix = LoadedVideo("stream", -1, np.stack(self.vectors, axis=-2), task=self.task)
        return float(self.module.score_video(prefix)[-1])


SCORERS = {"causal": CausalScorer, "prefix": PrefixScorer}
