"""The paper's AP/AR/F1 on hand-computed cases, and the standard AUCs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from sklearn.metrics import average_precision_score, roc_auc_score

from timid.metrics import VideoScores, auc_metrics, evaluate_scores, paper_metrics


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


def test_mismatched_and_empty_inputs():
    with pytest.raises(ValueError, match="video v: 3 segment scores but 2 segments"):
        evaluate_scores([VideoScores("v", 1, np.zeros(3), np.zeros(32))])
    with pytest.raises(ValueError, match="test set is empty"):
        evaluate_scores([])
