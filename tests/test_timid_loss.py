"""MIL pooling, BCE and the contrastive term."""

from __future__ import annotations

import pytest
import torch
from pytorch_metric_learning.losses import ContrastiveLoss
from torch.nn import functional as F

from timid.models.timid.loss import (
    TIMIDLoss,
    masked_mean,
    mil_pool,
    sparsity,
    topk_count,
)


def test_topk_count():
    assert [topk_count(t) for t in (1, 31, 32, 63, 64, 200)] == [1, 1, 1, 1, 2, 6]


def test_pooling_uses_valid_segments_only():
    logits = torch.zeros(2, 70)
    logits[0, :3] = torch.tensor([1.0, 5.0, 2.0])
    logits[0, 3:] = 100.0  # padding of video 0 (length 3)
    logits[1, :64] = torch.arange(64, dtype=torch.float32)
    logits[1, 64:] = 1000.0  # padding of video 1 (length 64)
    pooled = mil_pool(logits, torch.tensor([3, 64]), torch.tensor([0, 1]))
    assert pooled.tolist() == [5.0, pytest.approx((63 + 62) / 2)]  # max; mean of top 2


def test_mistake_video_top1_when_short():
    logits = torch.tensor([[0.5, -1.0, 3.0, 0.0]])
    assert mil_pool(logits, torch.tensor([4]), torch.tensor([1])).item() == 3.0


def test_masked_mean():
    features = torch.tensor([[[1.0], [3.0], [99.0]]])
    assert masked_mean(features, torch.tensor([2])).item() == 2.0


def test_total_is_bce_plus_weighted_contrastive():
    torch.manual_seed(0)
    logits, features = torch.randn(4, 10), torch.randn(4, 10, 5)
    lengths, labels = torch.tensor([10, 8, 6, 10]), torch.tensor([0, 1, 0, 1])
    out = TIMIDLoss(contrastive_weight=0.5)(logits, features, lengths, labels)
    bce = F.binary_cross_entropy_with_logits(mil_pool(logits, lengths, labels), labels.float())
    con = ContrastiveLoss(pos_margin=0, neg_margin=1)(masked_mean(features, lengths), labels)
    torch.testing.assert_close(out["bce"], bce)
    torch.testing.assert_close(out["contrastive"], con)
    torch.testing.assert_close(out["loss"], bce + 0.5 * con)


def test_contrastive_term_separates_classes():
    close = torch.tensor([[[1.0, 0.0]], [[1.0, 0.0]], [[0.99, 0.01]], [[1.0, 0.02]]])
    apart = torch.tensor([[[1.0, 0.0]], [[0.0, 1.0]], [[1.0, 0.0]], [[0.0, 1.0]]])
    lengths, labels = torch.ones(4, dtype=torch.long), torch.tensor([0, 1, 0, 1])
    loss = TIMIDLoss()
    logits = torch.zeros(4, 1)
    assert loss(logits, apart, lengths, labels)["contrastive"] < \
        loss(logits, close, lengths, labels)["contrastive"]


def test_sparsity_is_the_mean_probability_of_the_mistake_videos_valid_segments():
    logits = torch.tensor([[0.0, 0.0, 50.0], [10.0, -10.0, 99.0], [0.0, 0.0, 0.0]])
    lengths, labels = torch.tensor([3, 2, 3]), torch.tensor([0, 1, 1])
    # video 0 is normal (left out), video 1's padding (99) is left out
    expected = ((torch.sigmoid(torch.tensor(10.0)) + torch.sigmoid(torch.tensor(-10.0))) / 2 + 0.5) / 2
    assert sparsity(logits, lengths, labels).item() == pytest.approx(expected.item())
    assert sparsity(logits, lengths, torch.tensor([0, 0, 0])).item() == 0.0


def test_sparsity_weight_adds_its_term_and_zero_keeps_the_papers_loss():
    torch.manual_seed(0)
    logits, features = torch.randn(4, 10), torch.randn(4, 10, 5)
    lengths, labels = torch.tensor([10, 8, 6, 10]), torch.tensor([0, 1, 0, 1])
    paper = TIMIDLoss()(logits, features, lengths, labels)
    assert "sparsity" not in paper
    sparse = TIMIDLoss(sparsity_weight=2.0)(logits, features, lengths, labels)
    assert sparse["loss"].item() == pytest.approx(
        (paper["loss"] + 2.0 * sparsity(logits, lengths, labels)).item())


def test_sparsity_pushes_down_every_segment_of_a_mistake_video_only():
    logits = torch.zeros(2, 4, requires_grad=True)
    sparsity(logits, torch.tensor([4, 4]), torch.tensor([0, 1])).backward()
    assert (logits.grad[0] == 0).all() and (logits.grad[1] > 0).all()
