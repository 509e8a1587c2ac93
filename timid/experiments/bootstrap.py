"""Paired bootstrap: the F1 difference between two configurations with its 95 % interval.

Two configurations (model, variant) trained over the same seeds are scored on the same
test executions. Each of ``resamples`` draws takes the test executions with replacement
(every view and segment of a drawn execution comes along) and the seeds with replacement;
the same draw serves both configurations, so what the executions and seeds share cancels
out of the difference. The 2.5th and 97.5th percentiles of the drawn differences give the
interval; a difference counts (*win* or *loss*) only when its interval leaves out 0.

The paper's F1 of a draw is computed from counts: per execution, seed and threshold of
:data:`timid.metrics.PAPER_THRESHOLDS`, the segments predicted positive and the true
positives among them, and per execution the positive segments; a draw's totals are the
counts weighted by how often it drew each execution (equal to
:func:`timid.metrics.paper_metrics` on the drawn segments). Scores come from each run's
:data:`~timid.engine.TEST_SCORES` file (:func:`timid.engine.save_test_scores`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from timid.engine import TEST_SCORES
from timid.errors import TimidError
from timid.experiments.stats import LOSS, NOISE, WIN
from timid.io import read_json
from timid.metrics import PAPER_THRESHOLDS
from timid.paths import episode_of

RESAMPLES = 2000


@dataclass(frozen=True)
class Counts:
    """The paper-metric counts of one configuration on one test set, per seed and execution."""

    executions: tuple[str, ...]
    predicted: np.ndarray  # (seeds, executions, thresholds)
    hits: np.ndarray  # (seeds, executions, thresholds)
    positives: np.ndarray  # (executions,)


def video_counts(probabilities, truth) -> tuple[np.ndarray, np.ndarray, int]:
    """One video's predicted positives and hits at each threshold, and its positives."""
    probabilities, truth = np.asarray(probabilities, dtype=np.float64), np.asarray(truth, bool)
    predicted = probabilities[None, :] >= PAPER_THRESHOLDS[:, None]
    return predicted.sum(1), (predicted & truth[None, :]).sum(1), int(truth.sum())


def counts_of(runs: list[list[dict]], source: str = "runs") -> Counts:
    """:class:`Counts` of one configuration from each seed's scored videos (``key``,
    ``probabilities``, ``truth``); every seed must have scored the same videos."""
    keys = sorted(video["key"] for video in runs[0])
    executions = tuple(sorted({episode_of(key) for key in keys}))
    index = {execution: i for i, execution in enumerate(executions)}
    shape = (len(runs), len(executions), len(PAPER_THRESHOLDS))
    predicted, hits = np.zeros(shape), np.zeros(shape)
    positives = np.zeros(len(executions))
    for s, videos in enumerate(runs):
        if sorted(video["key"] for video in videos) != keys:
            raise TimidError(f"{source}: seed {s} scored other test videos than seed 0")
        for video in videos:
            p, h, n = video_counts(video["probabilities"], video["truth"])
            e = index[episode_of(video["key"])]
            predicted[s, e] += p
            hits[s, e] += h
            if s == 0:
                positives[e] += n
    return Counts(executions, predicted, hits, positives)


def load_counts(run_dirs: list[str | os.PathLike], test_set: str) -> Counts:
    """:class:`Counts` of one configuration's runs (one per seed) on test set ``test_set``."""
    runs = []
    for run_dir in run_dirs:
        path = Path(run_dir) / TEST_SCORES
        if not path.is_file():
            raise TimidError(f"{path}: no test scores (a run of older code: train it again)")
        scored = read_json(path)
        if test_set not in scored:
            raise TimidError(f"{path}: no test set {test_set!r} (it has: {', '.join(scored)})")
        runs.append(scored[test_set])
    return counts_of(runs, str(run_dirs[0]))


def f1_of(predicted: np.ndarray, hits: np.ndarray, positives: np.ndarray) -> np.ndarray:
    """The paper's F1 from totals (thresholds on the last axis; ``positives`` broadcast)."""
    precision = np.divide(hits, predicted, out=np.zeros_like(hits, dtype=float), where=predicted > 0)
    positives = np.broadcast_to(np.asarray(positives, dtype=float)[..., None], hits.shape)
    recall = np.divide(hits, positives, out=np.zeros_like(hits, dtype=float), where=positives > 0)
    ap, ar = precision.mean(-1), recall.mean(-1)
    return np.divide(2 * ap * ar, ap + ar, out=np.zeros_like(ap), where=ap + ar > 0)


def drawn_f1(counts: Counts, weights: np.ndarray, seeds: np.ndarray) -> np.ndarray:
    """``(draws,)`` mean F1 over the drawn seeds (``seeds``: ``(draws, n)`` indices) of the
    drawn executions (``weights``: ``(draws, executions)`` counts of each)."""
    predicted = np.einsum("be,set->bst", weights, counts.predicted)
    hits = np.einsum("be,set->bst", weights, counts.hits)
    f1 = f1_of(predicted, hits, (weights @ counts.positives)[:, None])  # (draws, seeds)
    return np.take_along_axis(f1, seeds, axis=1).mean(axis=1)


def paired_difference(terms: list[tuple[Counts, Counts, float]], higher_is_better: bool = True,
                      resamples: int = RESAMPLES, seed: int = 0) -> dict:
    """The seeds' mean of ``sum(weight * (F1_a - F1_b))`` over ``terms`` (each a pair of
    configurations on one test set: one term compares F1, two with weights 1 and -1 compare
    a drop between domains), with its bootstrap 95 % interval and verdict for ``a``."""
    rng = np.random.default_rng(seed)
    n_seeds = {len(c.predicted) for a, b, _ in terms for c in (a, b)}
    if len(n_seeds) != 1:
        raise TimidError(f"paired comparison of runs with different seed counts: {sorted(n_seeds)}")
    n = n_seeds.pop()
    drawn_seeds = rng.integers(0, n, (resamples, n))
    everything = np.arange(n)[None]  # every seed once
    observed, draws = 0.0, np.zeros(resamples)
    for a, b, weight in terms:
        if a.executions != b.executions:
            raise TimidError("paired comparison of runs scored on other test executions")
        ones = np.ones((1, len(a.executions)))
        weights = rng.multinomial(len(a.executions), ones[0] / len(a.executions), resamples)
        observed += weight * float(drawn_f1(a, ones, everything)[0] - drawn_f1(b, ones, everything)[0])
        draws += weight * (drawn_f1(a, weights, drawn_seeds) - drawn_f1(b, weights, drawn_seeds))
    low, high = np.percentile(draws, [2.5, 97.5])
    verdict = NOISE if low <= 0 <= high else (WIN if (low > 0) == higher_is_better else LOSS)
    return {"difference": observed, "low": float(low), "high": float(high), "verdict": verdict,
            "seeds": n, "executions": len(terms[0][0].executions)}
