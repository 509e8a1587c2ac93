"""The TIMID network, top to bottom, with the equations of the paper beside the code.

Input: segment features ``(B, T, D)`` (already standardised), their valid
``lengths`` ``(B,)`` and the two prompt embeddings ``(2, D_text)`` (row 0 task,
row 1 mistake) or one pair per video ``(B, 2, D_text)``. Output: one mistake
logit per segment ``(B, T)`` and the aligned features the contrastive loss reads.
The paper's section "VAD architecture for Temporal Mistake Detection":

* temporal context, on ``X + PE`` (sinusoidal positional encoding, which
  belongs to this block): ``E = QK^T / sqrt(d_k) + G`` with the learnable prior
  ``G_ij = exp(-|gamma (i-j)^2 + beta|)``; a global (unmasked) and a causal
  (lower-triangular) stream fused by ``sigmoid(alpha)``; residual, LayerNorm and
  a two-layer point-wise projection to ``out_dim``: ``Z_time``;
* semantic alignment: cross-attention, queries from ``Z_time``, keys and values
  from the prompts, ``Z_sem = LayerNorm(Context + Q)``;
* a linear classifier, one logit per segment.

``config.blocks``: ``full``; ``semantic_only`` (the temporal block, positional
encoding included, replaced by a linear map, so it sees no order at all);
``temporal_only`` (no semantic alignment, the classifier reads ``Z_time``). The
switches that follow the authors' public code are described in
:mod:`timid.models.timid.config`. Padding (steps at or beyond a video's length)
is masked out of every attention and normalisation; outputs at padded steps are
meaningless and set to zero.

The causal mode (``forward(..., causal=True)``, for monitoring a live video)
gives each step the output it has from the past and present alone: every
attention is restricted to keys ``j <= i`` (over the past, the global stream is
the causal one, so the ``alpha`` mix no longer matters), the release's
normalisations over time (of the context, of ``Z_sem``) use steps ``0..i`` and
the later layers read the earlier steps as they were. :class:`TIMIDStream`
computes the same one step at a time with the past's keys and values cached,
``O(t)`` a step.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import torch
from torch import nn
from torch.nn import functional as F

from timid.models.timid.config import TIMIDConfig

NORM_EPS = 1e-5  # the joint normalisation's
L2_EPS = 1e-12  # the smallest norm the L2 normalisation over time divides by (F.normalize's)


class TIMIDOutput(NamedTuple):
    logits: torch.Tensor  # (B, T) segment logits, 0 at padded steps
    features: torch.Tensor  # (B, T, F) aligned features, 0 at padded steps


def valid_mask(lengths: torch.Tensor, steps: int) -> torch.Tensor:
    """``(B, T)`` boolean mask, True on the valid steps of each sequence."""
    return torch.arange(steps, device=lengths.device)[None, :] < lengths[:, None]


def sinusoidal_encoding(steps: int, dim: int, device=None, dtype=torch.float32,
                        start: int = 0) -> torch.Tensor:
    """The standard ``(T, D)`` sine/cosine positional encoding (Vaswani et al.) of positions
    ``start .. start + T - 1``."""
    position = torch.arange(start, start + steps, device=device, dtype=torch.float32)[:, None]
    div = torch.exp(torch.arange(0, dim, 2, device=device, dtype=torch.float32)
                    * (-math.log(10000.0) / dim))
    encoding = torch.zeros(steps, dim, device=device, dtype=torch.float32)
    encoding[:, 0::2] = torch.sin(position * div)
    encoding[:, 1::2] = torch.cos(position * div)[:, : dim // 2]
    return encoding.to(dtype)


def power_normalise(x: torch.Tensor, eps: float = 1e-8) -> torch.Tensor:
    """``sign(x) sqrt(|x|)`` (``eps`` keeps the gradient finite at 0)."""
    return torch.sign(x) * torch.sqrt(x.abs() + eps)


def power_l2_over_time(x: torch.Tensor, mask: torch.Tensor, causal: bool = False,
                       eps: float = L2_EPS) -> torch.Tensor:
    """:func:`power_normalise`, then each channel of ``(B, T, C)`` divided by its L2 norm over
    the valid steps (``causal``: over the valid steps ``0..t``); zero at padded steps."""
    x = power_normalise(x) * mask[..., None]
    squares = x.square()
    total = squares.cumsum(1) if causal else squares.sum(1, keepdim=True)
    return x / torch.sqrt(total.clamp(min=eps ** 2))  # clamped before sqrt: finite gradients


def joint_layer_norm(x: torch.Tensor, mask: torch.Tensor, eps: float = NORM_EPS,
                     causal: bool = False) -> torch.Tensor:
    """Normalise each sequence over its valid steps and all channels together (no affine).

    ``causal``: step ``t`` with the statistics of the valid steps ``0..t`` only
    (:class:`RunningMoments`, as a stream has them).
    """
    weight = mask[..., None].to(x.dtype)
    if causal:
        mean, var = RunningMoments.cumulative(x * weight, weight.expand_as(x))
        return (x - mean) / torch.sqrt(var + eps) * weight
    count = weight.sum((1, 2), keepdim=True).clamp(min=1) * x.shape[-1]
    mean = (x * weight).sum((1, 2), keepdim=True) / count
    var = (((x - mean) * weight) ** 2).sum((1, 2), keepdim=True) / count
    return (x - mean) / torch.sqrt(var + eps) * weight


class RunningMoments:
    """Mean and variance over all channels of the steps so far, in float64 (``E[x^2] - E[x]^2``)."""

    def __init__(self) -> None:
        self.total = self.squares = self.count = 0.0

    @staticmethod
    def cumulative(x: torch.Tensor, weight: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(B, T, 1)`` mean and variance of steps ``0..t`` of ``x`` ``(B, T, C)`` (zero where
        ``weight`` is 0)."""
        x64 = x.double()
        count = weight.double().sum(-1).cumsum(1).clamp(min=1)[..., None]
        mean = x64.sum(-1).cumsum(1)[..., None] / count
        var = ((x64 ** 2).sum(-1).cumsum(1)[..., None] / count - mean ** 2).clamp(min=0)
        return mean.to(x.dtype), var.to(x.dtype)

    def update(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Add one step ``(B, 1, C)``; the mean and variance so far, ``(B, 1, 1)``."""
        x64 = x.double()
        self.total = self.total + x64.sum(-1, keepdim=True)
        self.squares = self.squares + (x64 ** 2).sum(-1, keepdim=True)
        self.count += x.shape[-1]
        mean = self.total / self.count
        var = (self.squares / self.count - mean ** 2).clamp(min=0)
        return mean.to(x.dtype), var.to(x.dtype)


def join_heads(context: torch.Tensor) -> torch.Tensor:
    """``(B, heads, T, head_dim)`` -> ``(B, T, hidden)``."""
    batch, _, steps, _ = context.shape
    return context.transpose(1, 2).reshape(batch, steps, -1)


def optional_dropout(p: float, enabled: bool) -> nn.Module:
    return nn.Dropout(p) if enabled else nn.Identity()


class TemporalContext(nn.Module):
    """Self-attention with a learnable distance prior, global and causal streams."""

    def __init__(self, config: TIMIDConfig) -> None:
        super().__init__()
        dim, hidden = config.feature_dim, config.hidden_dim
        self.config = config
        self.heads, self.head_dim = config.heads, hidden // config.heads
        self.qkv = nn.Linear(dim, 3 * hidden)
        self.merge = nn.Linear(hidden, dim)
        # a switched-off prior or causal stream has no parameters (nothing would train them)
        self.gamma = nn.Parameter(torch.tensor(float(config.gamma))) if config.prior else None
        self.beta = nn.Parameter(torch.tensor(float(config.beta))) if config.prior else None
        self.alpha = nn.Parameter(torch.tensor(0.0)) if config.causal else None
        self.norm = nn.LayerNorm(dim)
        self.dropout = optional_dropout(config.dropout, config.extra_dropout)
        layers = [nn.Linear(dim, dim // 2), nn.GELU(), nn.Dropout(config.dropout),
                  nn.Linear(dim // 2, config.out_dim)]
        if config.output_gelu:
            layers += [nn.GELU(), nn.Dropout(config.dropout)]
        self.project = nn.Sequential(*layers)

    def prior(self, steps: int, device, query: int | None = None) -> torch.Tensor:
        """``G_ij = exp(-|gamma (i-j)^2 + s beta|)``, shape ``(T, T)`` (``(1, T)``: the row of
        the query step ``query``); ``s`` is ``prior_sign``; zeros when the prior is switched off.
        Computed in float32 (distances grow as ``T^2``), returned in the block's dtype."""
        dtype = self.qkv.weight.dtype
        keys = torch.arange(steps, device=device, dtype=torch.float32)
        queries = keys if query is None else torch.tensor([float(query)], device=device)
        if not self.config.prior:
            return torch.zeros(len(queries), steps, device=device, dtype=dtype)
        distance = (queries[:, None] - keys[None, :]) ** 2
        return torch.exp(-torch.abs(self.gamma.float() * distance
                                    + self.config.prior_sign * self.beta.float())).to(dtype)

    def forward(self, x: torch.Tensor, mask: torch.Tensor, causal: bool) -> torch.Tensor:
        steps = x.shape[1]
        x = x + sinusoidal_encoding(steps, x.shape[-1], x.device, x.dtype)
        q, k, v = self.split_heads(x)
        energy = q @ k.transpose(-1, -2) / math.sqrt(self.head_dim) + self.prior(steps, x.device)
        keys = mask[:, None, None, :]
        lower = torch.ones(steps, steps, dtype=torch.bool, device=x.device).tril()
        if causal:  # over the past and present, the global stream is the causal one
            context = self._attend(energy, keys & lower, v)
        else:
            context = self._attend(energy, keys, v)
            if self.config.causal:
                weight = torch.sigmoid(self.alpha)
                context = weight * context + (1 - weight) * self._attend(energy, keys & lower, v)
        context = join_heads(context)
        if self.config.context_norm:
            context = power_l2_over_time(context, mask, causal=causal)
        return self.project(self.norm(self.merged(x, context)))

    def split_heads(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``Q, K, V`` of ``x`` ``(B, T, D)``, each ``(B, heads, T, head_dim)``."""
        batch, steps, _ = x.shape
        return tuple(t.view(batch, steps, self.heads, self.head_dim).transpose(1, 2)
                     for t in self.qkv(x).chunk(3, dim=-1))

    def merged(self, x: torch.Tensor, context: torch.Tensor) -> torch.Tensor:
        """``X + merge(context)`` before the LayerNorm; ``context`` ``(B, T, hidden)``."""
        return x + self.dropout(self.merge(context))

    def _attend(self, energy: torch.Tensor, allowed: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
        # A query with no allowed key (a padded step) would give NaN; it sees itself instead.
        eye = torch.eye(energy.shape[-1], dtype=torch.bool, device=energy.device)
        allowed = allowed | (~allowed.any(-1, keepdim=True) & eye)
        weights = torch.softmax(energy.masked_fill(~allowed, float("-inf")), dim=-1)
        return self.dropout(weights) @ v


class SemanticAlignment(nn.Module):
    """Cross-attention from segment features (queries) to the prompt pair (keys, values)."""

    def __init__(self, config: TIMIDConfig) -> None:
        super().__init__()
        width = config.cross_width
        self.q = nn.Linear(config.out_dim, width)
        self.k = nn.Linear(config.text_dim, width)
        self.v = nn.Linear(config.text_dim, width)
        self.norm = None if config.joint_norm else nn.LayerNorm(width)
        self.dropout = optional_dropout(config.dropout, config.extra_dropout)
        self.scale = math.sqrt(width)

    def forward(self, z: torch.Tensor, prompts: torch.Tensor, mask: torch.Tensor,
                causal: bool = False) -> torch.Tensor:
        """``Z_sem``: per step, or (``joint_norm``) over the valid steps and channels together."""
        residual = self.residual(z, prompts)
        if self.norm is None:
            return joint_layer_norm(residual, mask, causal=causal)
        return self.norm(residual)

    def residual(self, z: torch.Tensor, prompts: torch.Tensor) -> torch.Tensor:
        """``Context + Q`` before the normalisation."""
        q, k, v = self.q(z), self.k(prompts), self.v(prompts)
        weights = torch.softmax(q @ k.transpose(-1, -2) / self.scale, dim=-1)
        return self.dropout(weights @ v) + q


class CausalConvHead(nn.Module):
    """One logit per step from the last ``kernel`` steps (left zero padding): ``(B, T, F) -> (B, T, 1)``."""

    def __init__(self, dim: int, kernel: int) -> None:
        super().__init__()
        self.kernel = kernel
        self.conv = nn.Conv1d(dim, 1, kernel)

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        padded = F.pad(z.transpose(1, 2), (self.kernel - 1, 0))
        return self.conv(padded).transpose(1, 2)


class TIMID(nn.Module):
    """TIMID: temporal context + semantic alignment + classifier, as ``config`` says."""

    def __init__(self, config: TIMIDConfig) -> None:
        super().__init__()
        self.config = config
        if config.blocks == "semantic_only":
            self.temporal = None
            self.linear_time = nn.Linear(config.feature_dim, config.out_dim)
        else:
            self.temporal = TemporalContext(config)
        if config.blocks == "temporal_only":
            self.semantic = None
            self.classifier = CausalConvHead(config.out_dim, config.head_kernel) \
                if config.head_kernel else nn.Linear(config.out_dim, 1)
        else:
            self.semantic = SemanticAlignment(config)
            self.classifier = nn.Linear(config.cross_width, 1)
        if config.init == "xavier":
            xavier_weights(self)

    def forward(self, features: torch.Tensor, lengths: torch.Tensor,
                prompts: torch.Tensor, causal: bool = False) -> TIMIDOutput:
        """Logits and aligned features; ``causal``: each step from the past and present alone."""
        self._check(features, lengths, prompts)
        mask = valid_mask(lengths, features.shape[1])
        if self.temporal is None:
            z = self.linear_time(features)
        else:
            z = self.temporal(features, mask, causal=causal)
        if self.semantic is not None:
            z = self.semantic(z, prompts, mask, causal=causal)  # a shared pair broadcasts
        z = z * mask[..., None]
        logits = self.classifier(z).squeeze(-1) * mask
        return TIMIDOutput(logits, z)

    def stream(self, prompts: torch.Tensor) -> TIMIDStream:
        """The causal mode one step at a time (:class:`TIMIDStream`)."""
        return TIMIDStream(self, prompts)

    def _check(self, features: torch.Tensor, lengths: torch.Tensor, prompts: torch.Tensor) -> None:
        dim, text_dim = self.config.feature_dim, self.config.text_dim
        if features.dim() != 3 or features.shape[-1] != dim:
            raise ValueError(f"features must be (B, T, {dim}), got {tuple(features.shape)}")
        if lengths.shape != features.shape[:1]:
            raise ValueError(f"lengths must be ({features.shape[0]},), got {tuple(lengths.shape)}")
        if prompts.shape[-1] != text_dim or prompts.shape[-2] != 2:
            raise ValueError(f"prompts must be (2, {text_dim}) or (B, 2, {text_dim}), "
                             f"got {tuple(prompts.shape)}")


class TIMIDStream:
    """TIMID's causal mode fed one step at a time, the past's keys and values cached.

    :meth:`push` takes step ``t``'s (standardised) features ``(B, D)`` and returns
    its logits ``(B,)``, equal to ``forward(..., causal=True)`` at step ``t``: one
    attention row over ``t + 1`` keys, running sums of squares for the context's L2
    normalisation over time, running moments for the joint normalisation, the last
    ``k`` inputs of a causal head. Eval mode only (no dropout).
    """

    def __init__(self, net: TIMID, prompts: torch.Tensor) -> None:
        self.net, self.prompts, self.steps = net, prompts, 0
        self.keys = self.values = self.window = None
        self.squares = 0.0
        self.moments = RunningMoments()

    @torch.no_grad()
    def push(self, x: torch.Tensor) -> torch.Tensor:
        net = self.net
        if net.training:
            raise RuntimeError("TIMIDStream runs the network in eval mode only")
        z = net.linear_time(x) if net.temporal is None else self._temporal(x)
        if net.semantic is not None:
            z = self._semantic(z[:, None])[:, 0]
        self.steps += 1
        if not isinstance(net.classifier, CausalConvHead):
            return net.classifier(z)[:, 0]
        if self.window is None:  # the head's left zero padding
            self.window = z.new_zeros(len(z), z.shape[-1], net.classifier.kernel)
        self.window = torch.cat([self.window[..., 1:], z[..., None]], dim=-1)
        return net.classifier.conv(self.window)[:, 0, 0]

    def _temporal(self, x: torch.Tensor) -> torch.Tensor:
        block, t = self.net.temporal, self.steps
        x = x[:, None] + sinusoidal_encoding(1, x.shape[-1], x.device, x.dtype, start=t)
        q, k, v = block.split_heads(x)
        self._cache(k, v)
        keys, values = self.keys[:, :, :t + 1], self.values[:, :, :t + 1]
        energy = q @ keys.transpose(-1, -2) / math.sqrt(block.head_dim) \
            + block.prior(t + 1, x.device, query=t)
        context = join_heads(torch.softmax(energy, dim=-1) @ values)
        if block.config.context_norm:
            context = power_normalise(context)
            self.squares = self.squares + context.square()
            context = context / torch.sqrt(self.squares.clamp(min=L2_EPS ** 2))
        return block.project(block.norm(block.merged(x, context)))[:, 0]

    def _semantic(self, z: torch.Tensor) -> torch.Tensor:
        semantic = self.net.semantic
        residual = semantic.residual(z, self.prompts)
        if semantic.norm is not None:
            return semantic.norm(residual)
        mean, var = self.moments.update(residual)
        return (residual - mean) / torch.sqrt(var + NORM_EPS)

    def _cache(self, k: torch.Tensor, v: torch.Tensor) -> None:
        """Append step t's keys and values, doubling the buffers when full."""
        t = self.steps
        if self.keys is None or t == self.keys.shape[2]:
            grown = [c.new_empty(*c.shape[:2], max(16, 2 * t), c.shape[-1]) for c in (k, v)]
            if self.keys is not None:
                grown[0][:, :, :t], grown[1][:, :, :t] = self.keys, self.values
            self.keys, self.values = grown
        self.keys[:, :, t], self.values[:, :, t] = k[:, :, 0], v[:, :, 0]


def xavier_weights(net: TIMID) -> None:
    """Xavier-uniform weights in the layers the release builds before its ``apply(weight_init)``:
    the temporal block's (``Q``, ``K`` and ``V`` each as the layer of its own it is there) and
    a causal head; biases and every other layer keep their default initialisation."""
    with torch.no_grad():
        if net.temporal is not None:
            for module in net.temporal.modules():
                if isinstance(module, nn.Linear):
                    for block in module.weight.chunk(3 if module is net.temporal.qkv else 1):
                        nn.init.xavier_uniform_(block)
        if isinstance(net.classifier, CausalConvHead):
            nn.init.xavier_uniform_(net.classifier.conv.weight)
