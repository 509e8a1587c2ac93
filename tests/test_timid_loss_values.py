"""TIMID's loss on long videos (T >= 64, so k > 1 and the top-k mean differs from the max), by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from pytorch_metric_learning.losses import ContrastiveLoss

from timid.models.timid.loss import TIMIDLoss, masked_mean, mil_pool, topk_count


def spread(length, steps=100, seed=0):
    """Distinct logits 0..length-1 in a shuffled order, then padding of 1000 up to ``steps``."""
    row = torch.full((steps,), 1000.0)
    row[:length] = torch.tensor(np.random.default_rng(seed).permutation(length), dtype=torch.float32)
    return row


@pytest.mark.parametrize("length,k", [(31, 1), (63, 1), (64, 2), (95, 2), (96, 3), (100, 3)])
def test_k_is_floor_of_t_over_32_at_least_1(length, k):
    assert topk_count(length) == k


@pytest.mark.parametrize("length,want", [
    (64, (63 + 62) / 2),        # k = 2
    (96, (95 + 94 + 93) / 3),   # k = 3
    (70, (69 + 68) / 2),
    (20, 19.0),                 # k = 1: the max
])
def test_mistake_video_pools_the_mean_of_its_top_k_valid_logits(length, want):
    pooled = mil_pool(spread(length)[None], torch.tensor([length]), torch.tensor([1]))
    assert pooled.item() == pytest.approx(want)


@pytest.mark.parametrize("length", [64, 96, 100])
def test_normal_video_pools_its_max_even_when_k_is_larger_than_1(length):
    pooled = mil_pool(spread(length)[None], torch.tensor([length]), torch.tensor([0]))
    assert pooled.item() == length - 1  # not the top-k mean (length - 1.5 or - 2)


def test_ties_at_the_top_and_a_mixed_batch():
    logits = torch.full((3, 80), -5.0)
    logits[0, :3] = 4.0  # three tied maxima, k = 2: mean 4
    logits[1, :2] = torch.tensor([4.0, 2.0])  # normal: 4
    logits[2, :2] = torch.tensor([4.0, 2.0])  # mistake, length 64: (4 + 2) / 2
    logits[2, 64:] = 50.0  # padding of video 2
    pooled = mil_pool(logits, torch.tensor([80, 80, 64]), torch.tensor([1, 0, 1]))
    assert pooled.tolist() == pytest.approx([4.0, 4.0, 3.0])


def test_bce_of_the_pooled_logits_by_hand():
    logits = torch.stack([spread(64, seed=1), spread(96, seed=2)])
    lengths, labels = torch.tensor([64, 96]), torch.tensor([0, 1])
    out = TIMIDLoss(contrastive_weight=0.0)(logits / 40, torch.zeros(2, 100, 3), lengths, labels)
    pooled = [63 / 40, (95 + 94 + 93) / 3 / 40]  # normal: max; mistake: top-3 mean
    want = (-math.log(1 - 1 / (1 + math.exp(-pooled[0]))) - math.log(1 / (1 + math.exp(-pooled[1])))) / 2
    assert out["bce"].item() == pytest.approx(want, rel=1e-5)
    assert out["loss"].item() == pytest.approx(want, rel=1e-5)


def test_contrastive_input_is_the_mean_over_valid_segments_only():
    rng = np.random.default_rng(4)
    features = rng.normal(size=(4, 70, 5))
    lengths = np.array([70, 64, 9, 33])
    features[np.arange(70)[None, :] >= lengths[:, None]] = 1e3  # padding far from everything
    means = np.stack([features[b, :n].mean(0) for b, n in enumerate(lengths)])
    labels = torch.tensor([0, 1, 0, 1])
    out = TIMIDLoss(contrastive_weight=0.25)(torch.zeros(4, 70), torch.tensor(features, dtype=torch.float32),
                                             torch.tensor(lengths), labels)
    want = ContrastiveLoss(pos_margin=0.0, neg_margin=1.0)(torch.tensor(means, dtype=torch.float32), labels)
    assert out["contrastive"].item() == pytest.approx(want.item(), rel=1e-5)
    assert out["loss"].item() == pytest.approx(out["bce"].item() + 0.25 * want.item(), rel=1e-5)


def test_contrastive_margins_by_hand():
    """Unit-normalised means: a same-class pair at distance d costs d, a cross-class pair max(0, 1 - d)."""
    a, b = np.array([1.0, 0.0]), np.array([math.cos(0.5), math.sin(0.5)])  # |a - b| = 2 sin(0.25)
    d = 2 * math.sin(0.25)
    features = torch.tensor(np.stack([a, b, a, a])[:, None, :], dtype=torch.float32)
    same = TIMIDLoss()(torch.zeros(4, 1), features, torch.ones(4, dtype=torch.long), torch.tensor([0, 0, 1, 1]))
    # same-class pairs (0,1): d, (2,3): 0 (not counted by the average of non-zero terms);
    # cross pairs (0,2), (0,3): max(0, 1 - 0) = 1; (1,2), (1,3): 1 - d
    pos, neg = d, (2 * 1 + 2 * (1 - d)) / 4
    assert same["contrastive"].item() == pytest.approx(pos + neg, rel=1e-4)


def test_masked_mean_of_one_step_is_that_step_and_of_none_is_zero():
    features = torch.tensor([[[2.0, -4.0], [9.0, 9.0]], [[7.0, 7.0], [7.0, 7.0]]])
    got = masked_mean(features, torch.tensor([1, 0]))
    assert got.tolist() == [[2.0, -4.0], [0.0, 0.0]]


def test_margins_are_passed_on_and_the_default_weight_is_one():
    """The same four means as above with margins 0.1 and 0.8: a same-class pair costs d - 0.1, a
    cross-class pair 0.8 - d; with the default weight the loss is BCE (log 2 for zero logits) + it."""
    a, b = np.array([1.0, 0.0]), np.array([math.cos(0.5), math.sin(0.5)])
    d = 2 * math.sin(0.25)
    features = torch.tensor(np.stack([a, b, a, a])[:, None, :], dtype=torch.float32)
    out = TIMIDLoss(pos_margin=0.1, neg_margin=0.8)(torch.zeros(4, 1), features,
                                                      torch.ones(4, dtype=torch.long), torch.tensor([0, 0, 1, 1]))
    want = (d - 0.1) + (2 * 0.8 + 2 * (0.8 - d)) / 4
    assert out["contrastive"].item() == pytest.approx(want, rel=1e-4)
    assert out["loss"].item() == pytest.approx(math.log(2) + want, rel=1e-4)
