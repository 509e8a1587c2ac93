"""How TIMID's inference time grows with video length, 16 to 4096 segments, full and causal modes.

* ``full``: the whole video in one pass (the attention is a T x T matrix);
* ``causal``: the causal mode in one pass (the same matrix, lower-triangular);
* ``stream``: the causal mode fed one segment at a time, the past's keys and values cached
  (step t attends to t keys: quadratic in all, with a small constant), as `timid monitor` runs;
* ``prefix``: the full model re-run on every prefix (what the stream replaces), up to 512
  segments, where it already costs seconds.

One thread, as `timid monitor` runs by default. Each curve is fitted by
:func:`timid.benchmarks.fit_scaling` (the log-log slope over the longer half, and
``a T + b T^2`` with its crossover ``a / b``, the length where the attention's quadratic
cost overtakes the linear one).
"""

from __future__ import annotations

import time

import numpy as np
import pytest
import torch

from timid.benchmarks import fit_scaling, record
from timid.data import LoadedVideo
from timid.monitor.scoring import SCORERS

pytestmark = pytest.mark.benchmark

LENGTHS = [16 * 2 ** k for k in range(9)]  # 16 .. 4096
PREFIX_MAX = 512


def best_of(run, features, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        run(features)
        times.append(time.perf_counter() - start)
    return min(times)


def streamed(module, features, mode):
    scorer = SCORERS[mode](module)
    for vector in features:
        scorer.push(vector)


def test_inference_time_against_video_length(default_module, one_thread):
    module, rng = default_module, np.random.default_rng(0)
    dim = module.config.feature_dim
    runs = {
        "full": lambda f: module.score_video(LoadedVideo("b", -1, f)),
        "causal": lambda f: module.score_causal(LoadedVideo("b", -1, f)),
        "stream": lambda f: streamed(module, f, "causal"),
        "prefix": lambda f: streamed(module, f, "prefix"),
    }
    modes = {mode: {"lengths": [], "seconds": []} for mode in runs}
    for run in runs.values():
        run(rng.normal(size=(16, dim)).astype(np.float32))  # warm-up
    for length in LENGTHS:
        features = rng.normal(size=(length, dim)).astype(np.float32)
        for mode, run in runs.items():
            if mode == "prefix" and length > PREFIX_MAX:
                continue
            repeats = 1 if mode == "prefix" or length > 1024 else 3
            modes[mode]["lengths"].append(length)
            modes[mode]["seconds"].append(best_of(run, features, repeats))
        print(f"\n{length:5d} segments: " + ", ".join(
            f"{m} {r['seconds'][-1] * 1e3:.1f} ms" for m, r in modes.items()
            if r["lengths"][-1] == length), end="")
    summary = {}
    for mode, result in modes.items():
        result["fit"] = fit_scaling(result["lengths"], result["seconds"])
        summary |= {f"{mode}_{key}": value for key, value in result["fit"].items()}
        summary[f"{mode}_seconds_at_{result['lengths'][-1]}"] = result["seconds"][-1]
    at = LENGTHS.index(PREFIX_MAX)
    summary |= {"stream_ms_per_segment_at_4096": 1e3 * modes["stream"]["seconds"][-1] / LENGTHS[-1],
                "prefix_over_stream_at_512": modes["prefix"]["seconds"][-1]
                / modes["stream"]["seconds"][at],
                "threads": torch.get_num_threads(), "modes": modes}
    record("scaling", summary)
    print()
    # the attention makes the one-pass modes superlinear at these lengths
    assert modes["full"]["fit"]["exponent"] > 1.0 and modes["causal"]["fit"]["exponent"] > 1.0
