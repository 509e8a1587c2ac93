"""The TIMID network and its two ablation variants.

Input: segment features ``(B, T, D)``, their valid ``lengths`` ``(B,)`` and the
two prompt embeddings ``(2, D_text)`` (row 0 task, row 1 mistake) or one pair per
video ``(B, 2, D_text)``. Output: one mistake logit per segment ``(B, T)`` and
the aligned features used by the contrastive loss. The equations are the
paper's (section "VAD architecture for Temporal Mistake Detection"):

* ``X + PE`` (sinusoidal positional encoding);
* temporal context: ``E = QK^T / sqrt(d_k) + G`` with the learnable prior
  ``G_ij = exp(-|gamma (i-j)^2 + beta|)``; a global (unmasked) and a causal
  (lower-triangular) stream fused by ``sigmoid(alpha)``; residual, LayerNorm and
  a two-layer point-wise projection to ``out_dim``;
* semantic alignment: cross-attention, queries from the temporal features,
  keys and values from the prompts, ``Z_sem = LayerNorm(Context + Q)``;
* a linear classifier, one logit per segment.

Variants: ``full``; ``semantic_only`` (temporal context replaced by a linear
map); ``temporal_only`` (no semantic alignment, the classifier reads
``Z_time``). Padding (steps at or beyond a video's length) is masked out of
every attention; outputs at padded steps are meaningless and set to zero.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import torch
from torch import nn

VARIANTS = ("full", "semantic_only", "temporal_only")


class TIMIDOutput(NamedTuple):
    logits: torch.Tensor  # (B, T) segment logits, 0 at padded steps
    features: torch.Tensor  # (B, T, F) aligned features, 0 at padded steps


def valid_mask(lengths: torch.Tensor, steps: int) -> torch.Tensor:
    """``(B, T)`` boolean mask, True on the valid steps of each sequence."""
    return torch.arange(steps, device=lengths.device)[None, :] < lengths[:, None]


def sinusoidal_encoding(steps: int, dim: int, device=None, dtype=torch.float32) -> torch.Tensor:
    """The standard ``(T, D)`` sine/cosine positional encoding (Vaswani et al.)."""
    position = torch.arange(steps, device=device, dtype=torch.float32)[:, None]
    div = torch.exp(torch.arange(0, dim, 2, device=device, dtype=torch.float32)
                    * (-math.log(10000.0) / dim))
    encoding = torch.zeros(steps, dim, device=device, dtype=torch.float32)
    encoding[:, 0::2] = torch.sin(position * div)
    encoding[:, 1::2] = torch.cos(position * div)[:, : dim // 2]
    return encoding.to(dtype)


class TemporalContext(nn.Module):
    """Self-attention with a learnable distance prior, global and causal streams."""

    def __init__(self, dim: int, hidden_dim: int, out_dim: int, heads: int,
                 dropout: float, gamma: float, beta: float) -> None:
        super().__init__()
        if hidden_dim % heads:
            raise ValueError(f"hidden_dim {hidden_dim} is not divisible by heads {heads}")
        self.heads, self.head_dim = heads, hidden_dim // heads
        self.qkv = nn.Linear(dim, 3 * hidden_dim)
        self.merge = nn.Linear(hidden_dim, dim)
        self.gamma = nn.Parameter(torch.tensor(float(gamma)))
        self.beta = nn.Parameter(torch.tensor(float(beta)))
        self.alpha = nn.Parameter(torch.tensor(0.0))
        self.norm = nn.LayerNorm(dim)
        self.dropout = nn.Dropout(dropout)
        self.project = nn.Sequential(
            nn.Linear(dim, dim // 2), nn.GELU(), nn.Dropout(dropout), nn.Linear(dim // 2, out_dim),
        )

    def prior(self, steps: int, device) -> torch.Tensor:
        """``G_ij = exp(-|gamma (i-j)^2 + beta|)``, shape ``(T, T)``."""
        idx = torch.arange(steps, device=device, dtype=torch.float32)
        distance = (idx[:, None] - idx[None, :]) ** 2
        return torch.exp(-torch.abs(self.gamma * distance + self.beta))

    def forward(self, x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        batch, steps, _ = x.shape
        q, k, v = (t.view(batch, steps, self.heads, self.head_dim).transpose(1, 2)
                   for t in self.qkv(x).chunk(3, dim=-1))
        energy = q @ k.transpose(-1, -2) / math.sqrt(self.head_dim) + self.prior(steps, x.device)
        keys = mask[:, None, None, :]
        causal = torch.ones(steps, steps, dtype=torch.bool, device=x.device).tril()
        global_ctx = self._attend(energy, keys, v)
        local_ctx = self._attend(energy, keys & causal, v)
        weight = torch.sigmoid(self.alpha)
        context = weight * global_ctx + (1 - weight) * local_ctx
        context = context.transpose(1, 2).reshape(batch, steps, -1)
        z = self.norm(x + self.dropout(self.merge(context)))
        return self.project(z)

    def _attend(self, energy: torch.Tensor, allowed: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
        # A query with no allowed key (a padded step) would give NaN; it sees itself instead.
        eye = torch.eye(energy.shape[-1], dtype=torch.bool, device=energy.device)
        allowed = allowed | (~allowed.any(-1, keepdim=True) & eye)
        weights = torch.softmax(energy.masked_fill(~allowed, float("-inf")), dim=-1)
        return self.dropout(weights) @ v


class SemanticAlignment(nn.Module):
    """Cross-attention from segment features (queries) to the prompt pair (keys, values)."""

    def __init__(self, dim: int, text_dim: int, hidden_dim: int, dropout: float) -> None:
        super().__init__()
        self.q = nn.Linear(dim, hidden_dim)
        self.k = nn.Linear(text_dim, hidden_dim)
        self.v = nn.Linear(text_dim, hidden_dim)
        self.norm = nn.LayerNorm(hidden_dim)
        self.dropout = nn.Dropout(dropout)
        self.scale = math.sqrt(hidden_dim)

    def forward(self, z: torch.Tensor, prompts: torch.Tensor) -> torch.Tensor:
        q, k, v = self.q(z), self.k(prompts), self.v(prompts)
        weights = torch.softmax(q @ k.transpose(-1, -2) / self.scale, dim=-1)
        return self.norm(self.dropout(weights @ v) + q)


class TIMID(nn.Module):
    """TIMID: temporal context + semantic alignment + linear classifier."""

    def __init__(self, feature_dim: int, text_dim: int, hidden_dim: int = 128, out_dim: int = 300,
                 heads: int = 1, dropout: float = 0.2, gamma: float = 0.08, beta: float = 0.2,
                 variant: str = "full") -> None:
        super().__init__()
        if variant not in VARIANTS:
            raise ValueError(f"unknown variant {variant!r} (choose from: {', '.join(VARIANTS)})")
        self.feature_dim, self.text_dim, self.variant = feature_dim, text_dim, variant
        if variant == "semantic_only":
            self.temporal = None
            self.linear_time = nn.Linear(feature_dim, out_dim)
        else:
            self.temporal = TemporalContext(feature_dim, hidden_dim, out_dim, heads, dropout,
                                            gamma, beta)
        if variant == "temporal_only":
            self.semantic = None
            self.classifier = nn.Linear(out_dim, 1)
        else:
            self.semantic = SemanticAlignment(out_dim, text_dim, hidden_dim, dropout)
            self.classifier = nn.Linear(hidden_dim, 1)

    def forward(self, features: torch.Tensor, lengths: torch.Tensor,
                prompts: torch.Tensor) -> TIMIDOutput:
        self._check(features, lengths, prompts)
        batch, steps, _ = features.shape
        mask = valid_mask(lengths, steps)
        x = features + sinusoidal_encoding(steps, self.feature_dim, features.device, features.dtype)
        z = self.linear_time(x) if self.temporal is None else self.temporal(x, mask)
        if self.semantic is not None:
            if prompts.dim() == 2:
                prompts = prompts.expand(batch, -1, -1)
            z = self.semantic(z, prompts)
        z = z * mask[..., None]
        logits = self.classifier(z).squeeze(-1) * mask
        return TIMIDOutput(logits, z)

    def _check(self, features: torch.Tensor, lengths: torch.Tensor, prompts: torch.Tensor) -> None:
        if features.dim() != 3 or features.shape[-1] != self.feature_dim:
            raise ValueError(f"features must be (B, T, {self.feature_dim}), got {tuple(features.shape)}")
        if lengths.shape != features.shape[:1]:
            raise ValueError(f"lengths must be ({features.shape[0]},), got {tuple(lengths.shape)}")
        if prompts.shape[-1] != self.text_dim or prompts.shape[-2] != 2:
            raise ValueError(f"prompts must be (2, {self.text_dim}) or (B, 2, {self.text_dim}), "
                             f"got {tuple(prompts.shape)}")
