"""TIMID's training loss: MIL binary cross-entropy plus a contrastive term.

Only video labels are used. The segment logits ``S`` of a video are pooled on
its valid segments: a normal video keeps ``max(S)`` (any false alarm is
penalised), a mistake video the mean of its top ``k = max(1, floor(T/32))``
logits. BCE-with-logits is applied to the pooled score. The contrastive term
acts on each video's mean aligned feature over its valid segments, with
pytorch-metric-learning's ``ContrastiveLoss`` (positive margin 0, negative
margin 1, as in the authors' release), weighted by ``lambda``.

Not in the paper, off unless a recipe sets ``sparsity_weight``: the sparsity prior of
MIL anomaly detection (Sultani et al., CVPR 2018), the mean segment probability of the
mistake videos, which a mistake video's many normal segments should keep low (see
:mod:`timid.experiments.stability` for what it changes).
"""

from __future__ import annotations

import torch
from pytorch_metric_learning.losses import ContrastiveLoss
from torch import nn
from torch.nn import functional as F

from timid.models.timid.torch_model import valid_mask

TOPK_DIVISOR = 32


def topk_count(length: int) -> int:
    """``k = max(1, floor(T / 32))``: how many top segments a mistake video averages."""
    return max(1, length // TOPK_DIVISOR)


def mil_pool(logits: torch.Tensor, lengths: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
    """Pooled video logit ``(B,)``: max for label 0, mean of the top k for label 1."""
    mask = valid_mask(lengths, logits.shape[1])
    masked = logits.masked_fill(~mask, float("-inf"))
    ranked = masked.sort(dim=1, descending=True).values
    pooled = []
    for row, length, label in zip(ranked, lengths.tolist(), labels.tolist()):
        k = topk_count(length) if label else 1
        pooled.append(row[:k].mean())
    return torch.stack(pooled)


def masked_mean(features: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
    """Mean over the valid steps of ``(B, T, F)`` features: ``(B, F)``."""
    mask = valid_mask(lengths, features.shape[1]).to(features.dtype)
    return (features * mask[..., None]).sum(1) / lengths.clamp(min=1)[:, None].to(features.dtype)


def sparsity(logits: torch.Tensor, lengths: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
    """The mean segment probability of the mistake videos (0 when the batch has none)."""
    mistake = labels.bool()
    if not mistake.any():
        return logits.new_zeros(())
    probabilities = torch.sigmoid(logits[mistake])[..., None]
    return masked_mean(probabilities, lengths[mistake]).mean()


class TIMIDLoss(nn.Module):
    """``L = L_bce + lambda * L_con``; returns the total and both terms."""

    def __init__(self, contrastive_weight: float = 1.0, pos_margin: float = 0.0,
                 neg_margin: float = 1.0, sparsity_weight: float = 0.0) -> None:
        super().__init__()
        self.contrastive_weight, self.sparsity_weight = contrastive_weight, sparsity_weight
        self.contrastive = ContrastiveLoss(pos_margin=pos_margin, neg_margin=neg_margin)

    def forward(self, logits: torch.Tensor, features: torch.Tensor, lengths: torch.Tensor,
                labels: torch.Tensor) -> dict[str, torch.Tensor]:
        pooled = mil_pool(logits, lengths, labels)
        bce = F.binary_cross_entropy_with_logits(pooled, labels.to(pooled.dtype))
        con = self.contrastive(masked_mean(features, lengths), labels.long())
        losses = {"loss": bce + self.contrastive_weight * con, "bce": bce, "contrastive": con}
        if self.sparsity_weight:
            losses["sparsity"] = sparsity(logits, lengths, labels)
            losses["loss"] = losses["loss"] + self.sparsity_weight * losses["sparsity"]
        return losses
