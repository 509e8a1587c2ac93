"""The paper's AP/AR/F1 on hand-computed cases, and the standard AUCs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from sklearn.metrics import average_precision_score, roc_auc_score

from timid.metrics import (
    PAPER_THRESHOLDS,
    VideoScores,
    auc_metrics,
    evaluate_scores,
    paper_metrics,
    segments_to_frames,
    video_metrics,
)

PROBABILITIES = st.floats(0.0, 1.0, allow_nan=False)


def numpy_paper_metrics(p, truth):
    """The paper's definition in a few lines: mean over t in {0, .1, ..., 1} of P and R at p >= t."""
    predicted = p[None, :] >= np.round(np.arange(11) / 10, 1)[:, None]  # (11, N)
    hits = (predicted & truth.astype(bool)).sum(1)
    precision = np.where(predicted.sum(1) > 0, hits / np.maximum(predicted.sum(1), 1), 0.0)
    recall = hits / truth.sum() if truth.sum() else np.zeros(11)
    return precision.mean(), recall.mean()


def test_paper_metrics_hand_computed():
    # probabilities 0.05, 0.35, 0.65, 0.95; truth 0, 1, 0, 1; thresholds 0, .1, ..., 1
    # t=0: predict all 4 -> P 2/4, R 1; t=.1,.2,.3: {.35,.65,.95} -> P 2/3, R 1
    # t=.4,.5,.6: {.65,.95} -> P 1/2, R 1/2; t=.7,.8,.9: {.95} -> P 1, R 1/2; t=1: none -> P 0, R 0
    out = paper_metrics(np.array([0.05, 0.35, 0.65, 0.95]), np.array([0, 1, 0, 1]))
    ap = (0.5 + 3 * 2 / 3 + 3 * 0.5 + 3 * 1 + 0) / 11
    ar = (1 + 3 * 1 + 3 * 0.5 + 3 * 0.5 + 0) / 11
    assert out["AP"] == pytest.approx(ap)
    assert out["AR"] == pytest.approx(ar)
    assert out["F1"] == pytest.approx(2 * ap * ar / (ap + ar))


def test_threshold_is_inclusive_and_empty_prediction_scores_zero():
    out = paper_metrics(np.array([0.5, 0.0]), np.array([1, 0]))
    # t=0: both predicted (P .5, R 1); t=.1..0.5: only 0.5 (P 1, R 1); t=.6..1: none (0, 0)
    assert out["AP"] == pytest.approx((0.5 + 5) / 11)
    assert out["AR"] == pytest.approx(6 / 11)


def test_perfect_and_all_zero_cases():
    perfect = paper_metrics(np.array([1.0, 0.0]), np.array([1, 0]))
    assert perfect["AR"] == pytest.approx(1.0) and perfect["AP"] == pytest.approx((0.5 + 10) / 11)
    nothing = paper_metrics(np.array([0.0, 0.0]), np.array([0, 0]))
    assert nothing["AR"] == 0.0 and nothing["F1"] == 0.0
    with pytest.raises(ValueError, match="3 scores but 2 labels"):
        paper_metrics(np.zeros(3), np.zeros(2))


def test_auc_metrics_agree_with_sklearn():
    rng = np.random.default_rng(0)
    truth = rng.integers(0, 2, 200)
    scores = rng.random(200) + 0.3 * truth
    out = auc_metrics(scores, truth)
    assert out["roc_auc"] == pytest.approx(roc_auc_score(truth, scores), abs=1e-5)
    assert out["pr_auc"] == pytest.approx(average_precision_score(truth, scores), abs=1e-5)
    assert all(math.isnan(v) for v in auc_metrics(scores, np.zeros(200)).values())


def test_evaluate_scores_uses_segment_majority_and_frames():
    frames = np.array([1] * 8 + [0] * 8 + [0] * 10 + [1] * 6)  # 32 frames, 2 segments of 16
    video = VideoScores("v", 1, np.array([0.9, 0.2]), frames)
    assert video.segment_ground_truth().tolist() == [1, 0]  # 8/16 ties positive; 6/16 negative
    assert video.frame_probabilities().tolist() == [0.9] * 16 + [0.2] * 16
    normal = VideoScores("n", 0, np.array([0.1]), np.zeros(20, dtype=np.uint8))  # tail of 4 kept
    assert normal.frame_probabilities().tolist() == [0.1] * 20
    out = evaluate_scores([video, normal])
    assert out["segments"] == 3 and out["positive_segments"] == 1 and out["videos"] == 2
    assert out["video_roc_auc"] == pytest.approx(1.0)
    assert out["roc_auc"] == pytest.approx(
        roc_auc_score(np.concatenate([frames, np.zeros(20)]),
                      np.concatenate([video.frame_probabilities(), normal.frame_probabilities()])),
        abs=1e-6)


def test_the_eleven_thresholds_are_0_to_1_in_tenths():
    assert PAPER_THRESHOLDS.tolist() == [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]


def test_paper_metrics_on_100_segments_match_the_definition():
    """T >= 64 with ties and probabilities exactly on thresholds, against a numpy version."""
    rng = np.random.default_rng(3)
    p = np.concatenate([rng.random(80), np.arange(11) / 10, [0.5] * 9])  # 100 segments
    truth = (rng.random(100) < np.clip(p, 0.1, 0.9)).astype(np.uint8)
    ap, ar = numpy_paper_metrics(p, truth)
    out = paper_metrics(p, truth)
    assert out["AP"] == pytest.approx(ap) and out["AR"] == pytest.approx(ar)
    assert out["F1"] == pytest.approx(2 * ap * ar / (ap + ar))


def test_all_tied_probabilities_hand_values():
    # four segments at 0.3, truth 1, 0, 0, 0: t <= .3 (4 thresholds) predict all -> P 1/4, R 1
    out = paper_metrics(np.full(4, 0.3), np.array([1, 0, 0, 0]))
    assert out["AP"] == pytest.approx(4 * 0.25 / 11) and out["AR"] == pytest.approx(4 / 11)


@given(arrays(np.float64, st.integers(1, 80), elements=PROBABILITIES),
       st.data())
def test_paper_metrics_are_in_the_unit_interval_and_match_the_definition(p, data):
    truth = data.draw(arrays(np.uint8, p.shape, elements=st.integers(0, 1)))
    out = paper_metrics(p, truth)
    assert all(0.0 <= out[name] <= 1.0 for name in ("AP", "AR", "F1"))
    ap, ar = numpy_paper_metrics(p, truth)
    assert out["AP"] == pytest.approx(ap) and out["AR"] == pytest.approx(ar)
    assert min(out["AP"], out["AR"]) - 1e-12 <= out["F1"] <= max(out["AP"], out["AR"]) + 1e-12


def test_roc_auc_with_tied_scores_hand_value():
    # positives .5 and .9 against negatives .2 and .5: pairs won 1 + .5 (tie) + 1 + 1 = 3.5 of 4
    out = auc_metrics(np.array([0.2, 0.5, 0.5, 0.9]), np.array([0, 0, 1, 1]))
    assert out["roc_auc"] == pytest.approx(0.875)


MONOTONE = {"exp": np.exp, "cube": lambda x: x ** 3, "affine": lambda x: 3 * x - 7,
            "sigmoid": lambda x: 1 / (1 + np.exp(-x))}


@pytest.mark.parametrize("name", MONOTONE)
@given(scores=arrays(np.int64, st.integers(2, 60), elements=st.integers(-8, 8)), data=st.data())
def test_roc_auc_is_invariant_to_increasing_transforms(name, scores, data):
    """Integer scores (ties included) stay distinct in float32 under each transform."""
    truth = data.draw(arrays(np.int64, scores.shape, elements=st.integers(0, 1)))
    base = auc_metrics(scores / 4, truth)["roc_auc"]
    moved = auc_metrics(MONOTONE[name](scores / 4), truth)["roc_auc"]
    if truth.min() == truth.max():
        assert math.isnan(base) and math.isnan(moved)
    else:
        assert moved == pytest.approx(base, abs=1e-6)
        assert base == pytest.approx(roc_auc_score(truth, scores), abs=1e-6)


def test_video_score_is_the_max_not_the_mean():
    """A peaked mistake video beats a flat normal one by its max (0.9 > 0.5), not by its mean."""
    peaked = VideoScores("m", 1, np.array([0.9, 0.1, 0.1, 0.1]), np.repeat([1, 0, 0, 0], 16))
    flat = VideoScores("n", 0, np.full(4, 0.5), np.zeros(64, dtype=np.uint8))
    assert evaluate_scores([peaked, flat])["video_roc_auc"] == pytest.approx(1.0)
    # the reverse: mean ranks them right, max wrong
    spread = VideoScores("m", 1, np.full(4, 0.6), np.ones(64, dtype=np.uint8))
    spike = VideoScores("n", 0, np.array([0.95, 0.0, 0.0, 0.0]), np.zeros(64, dtype=np.uint8))
    assert evaluate_scores([spread, spike])["video_roc_auc"] == pytest.approx(0.0)


@pytest.mark.parametrize("n_frames,want", [
    (40, [0.1] * 16 + [0.2] * 16 + [0.3] * 8),  # tail of 8 >= 16 / 2: its own segment
    (39, [0.1] * 16 + [0.2] * 16 + [0.2] * 7),  # tail of 7 dropped: repeats the last segment
    (32, [0.1] * 16 + [0.2] * 16),
    (24, [0.1] * 16 + [0.2] * 8),
    (23, [0.1] * 16 + [0.1] * 7),
])
def test_frames_of_partial_segments(n_frames, want):
    segments = {40: 3, 39: 2, 32: 2, 24: 2, 23: 1}[n_frames]
    assert segments_to_frames(np.array([0.1, 0.2, 0.3])[:segments], n_frames).tolist() == want


def test_auc_of_a_single_class_is_nan_for_either_class():
    for truth in (np.zeros(5), np.ones(5)):
        out = auc_metrics(np.arange(5.0), truth)
        assert set(out) == {"pr_auc", "roc_auc"} and all(math.isnan(v) for v in out.values())


def test_auc_of_scores_outside_the_unit_interval_keeps_ties():
    # 33 tied logits: torch's vectorised sigmoid rounds the last one differently
    truth = np.ones(33, dtype=np.int64)
    truth[0] = 0
    assert auc_metrics(np.full(33, -7.75), truth)["roc_auc"] == pytest.approx(0.5)


def test_mismatched_and_empty_inputs():
    with pytest.raises(ValueError, match="video v: 3 segment scores but 2 segments"):
        evaluate_scores([VideoScores("v", 1, np.zeros(3), np.zeros(32))])
    with pytest.raises(ValueError, match="^no videos to evaluate: the test set is empty$"):
        evaluate_scores([])
    with pytest.raises(ValueError, match="^video u: no frame labels to evaluate against$"):
        VideoScores("u", 1, np.zeros(2)).segment_ground_truth()


def test_a_video_with_8_frame_segments():
    frames = np.array([0] * 8 + [1] * 4 + [0] * 4 + [1] * 3)  # 19 frames: 2 segments, tail of 3 dropped
    video = VideoScores("v", 1, np.array([0.2, 0.6]), frames, segment_length=8)
    assert video.segment_ground_truth().tolist() == [0, 1]
    assert video.frame_probabilities().tolist() == [0.2] * 8 + [0.6] * 11


def test_video_bce_of_the_top_probability_clipped_away_from_0_and_1():
    videos = [VideoScores("a", 1, np.array([0.2, 0.8])), VideoScores("b", 0, np.array([0.3, 0.1])),
              VideoScores("c", 0, np.array([1.0])), VideoScores("d", 1, np.array([0.0, 0.0]))]
    # c and d are certain and wrong: each costs -log(1e-7) instead of infinity
    want = (-math.log(0.8) - math.log(0.7) - 2 * math.log(1e-7)) / 4
    got = video_metrics(videos)
    assert got["video_bce"] == pytest.approx(want, rel=1e-9)
    # positives 0.8, 0.0 against negatives 0.3, 1.0: of the four pairs only (0.8, 0.3) is ordered right
    assert got["video_roc_auc"] == pytest.approx(0.25)
    with pytest.raises(ValueError, match="^no videos to evaluate$"):
        video_metrics([])


def test_auc_of_no_frames_is_nan():
    got = auc_metrics(np.array([]), np.array([]))
    assert math.isnan(got["pr_auc"]) and math.isnan(got["roc_auc"])


def test_one_frame_segments_pad_with_the_last_probability():
    assert segments_to_frames(np.array([0.1, 0.9]), 4, segment_length=1).tolist() == [0.1, 0.9, 0.9, 0.9]
