"""The paired bootstrap of F1 differences: counts equal the paper's metric, draws are paired."""

from __future__ import annotations

import numpy as np
import pytest

from timid.engine import TEST_SCORES
from timid.errors import TimidError
from timid.experiments import bootstrap
from timid.io import atomic_write_json
from timid.metrics import paper_metrics


def videos(rng, executions=6, views=2, segments=5, skill=0.0):
    """Scored videos of ``executions`` x ``views``: ``skill`` 0 scores at random, 1 perfectly."""
    out = []
    for e in range(executions):
        truth = rng.integers(0, 2, segments)
        for v in range(views):
            noise = rng.random(segments)
            out.append({"key": f"ep{e}__view{v}", "truth": truth.tolist(),
                        "probabilities": (skill * truth + (1 - skill) * noise).tolist()})
    return out


def test_counts_give_the_paper_f1_of_all_segments_and_of_a_weighted_draw():
    rng = np.random.default_rng(0)
    scored = videos(rng)
    counts = bootstrap.counts_of([scored])
    assert counts.executions == tuple(f"ep{e}" for e in range(6))
    everything = np.ones((1, 6))
    probabilities = np.concatenate([v["probabilities"] for v in scored])
    truth = np.concatenate([v["truth"] for v in scored])
    expected = paper_metrics(probabilities, truth)["F1"]
    assert bootstrap.drawn_f1(counts, everything, np.zeros((1, 1), int))[0] == pytest.approx(expected)
    # a draw of ep0 twice, ep3 once and nothing else: the F1 of those segments, repeated
    weights = np.array([[2, 0, 0, 1, 0, 0]])
    drawn = [v for v in scored if v["key"].startswith("ep0")] * 2 + \
        [v for v in scored if v["key"].startswith("ep3")]
    expected = paper_metrics(np.concatenate([v["probabilities"] for v in drawn]),
                             np.concatenate([v["truth"] for v in drawn]))["F1"]
    assert bootstrap.drawn_f1(counts, weights, np.zeros((1, 1), int))[0] == pytest.approx(expected)


def test_f1_of_nothing_predicted_or_no_positives_is_zero():
    zeros = np.zeros((1, 11))
    assert bootstrap.f1_of(zeros, zeros, np.zeros(1))[0] == 0.0


def test_a_better_model_wins_an_equal_one_is_within_noise_and_a_worse_one_loses():
    # the same generator seed draws the same truths for both
    good = bootstrap.counts_of([videos(np.random.default_rng(2), 24, skill=0.9) for _ in range(3)])
    bad = bootstrap.counts_of([videos(np.random.default_rng(2), 24, skill=0.0) for _ in range(3)])
    won = bootstrap.paired_difference([(good, bad, 1.0)])
    assert won["verdict"] == "win" and 0 < won["low"] <= won["difference"] <= won["high"]
    assert won["seeds"] == 3 and won["executions"] == 24
    assert bootstrap.paired_difference([(bad, good, 1.0)])["verdict"] == "loss"
    same = bootstrap.paired_difference([(good, good, 1.0)])
    assert same == same | {"difference": 0.0, "low": 0.0, "high": 0.0, "verdict": "within noise"}
    # a smaller drop is better: good falls to bad's level on the second set, bad stays
    drop = bootstrap.paired_difference([(good, bad, 1.0), (bad, bad, -1.0)], higher_is_better=False)
    assert drop["verdict"] == "loss" and drop["difference"] == pytest.approx(won["difference"])


def test_the_same_draw_is_taken_for_the_same_seed():
    rng = np.random.default_rng(3)
    a = bootstrap.counts_of([videos(rng, 12, skill=0.3) for _ in range(2)])
    b = bootstrap.counts_of([videos(rng, 12, skill=0.2) for _ in range(2)])
    assert bootstrap.paired_difference([(a, b, 1.0)], seed=5) == \
        bootstrap.paired_difference([(a, b, 1.0)], seed=5)


def test_runs_of_other_videos_or_seed_counts_are_refused(tmp_path):
    rng = np.random.default_rng(4)
    with pytest.raises(TimidError, match="seed 1 scored other test videos"):
        bootstrap.counts_of([videos(rng, 3), videos(rng, 4)])
    one, two = bootstrap.counts_of([videos(rng, 3)]), bootstrap.counts_of([videos(rng, 3)] * 2)
    with pytest.raises(TimidError, match="different seed counts"):
        bootstrap.paired_difference([(one, two, 1.0)])
    other = bootstrap.counts_of([[dict(v, key="x" + v["key"]) for v in videos(rng, 3)]])
    with pytest.raises(TimidError, match="other test executions"):
        bootstrap.paired_difference([(one, other, 1.0)])
    atomic_write_json(tmp_path / "run" / TEST_SCORES, {"sim": videos(rng, 2)})
    assert bootstrap.load_counts([tmp_path / "run"], "sim").executions == ("ep0", "ep1")
    with pytest.raises(TimidError, match="no test set 'shifted'"):
        bootstrap.load_counts([tmp_path / "run"], "shifted")
    with pytest.raises(TimidError, match="no test scores"):
        bootstrap.load_counts([tmp_path / "none"], "sim")
