"""PEL4VAD (Pu, Wu, Wang, 2024): prompt-enhanced context features for weakly supervised VAD.

Written from the paper ("Learning Prompt-Enhanced Context Features for
Weakly-Supervised Video Anomaly Detection", IEEE TIP 2024) and our reading of
its public release; the paper's baseline (iv), trained like TIMID on video
labels. Top to bottom:

* **Temporal context aggregation (TCA).** Self-attention over the segments with
  a distance adjacency added to the energies,
  ``E = Q K^T / sqrt(d_k) + G`` (``d_k`` the hidden width), ``G_ij = exp(-|w (i-j)^2 - b|)`` (``w``, ``b``
  learnable, initialised to ``gamma``, ``bias``); a global stream ``softmax(E) V``
  and a local one whose keys are limited to a window of ``window`` steps around
  the query, fused by ``sigmoid(alpha)``; then (``power_norm``) the power
  normalisation ``sqrt(relu(c)) - sqrt(relu(-c))`` and an L2 normalisation;
  an output projection back to ``D``, a residual and a LayerNorm.
* A point-wise two-layer projection ``D -> D/2 -> out_dim`` (GELU, dropout). The
  ``D/2`` activations are the *video features* that prompt-enhanced learning
  aligns with the text (D/2 = 512 = CLIP's width in the paper, I3D being 1024).
* **Causal convolution classifier.** ``Conv1d(out_dim, 1, kernel)`` on the
  sequence padded with ``kernel - 1`` steps on the left, so a segment's score
  depends only on itself and the past; a sigmoid gives its probability.
* **Prompt-enhanced learning** (:func:`prompt_alignment_loss`). From the
  segment probabilities ``p``, anomaly and normal attention over time
  ``a = L1norm(exp(s p) - 1)`` and ``n = L1norm(exp(s (1 - p)) - 1)`` (``s = 10``)
  pool each video's features: a normal video gives its anomaly-pooled feature,
  of the normal class (the release's ``get_cas`` pools every video's foreground with
  ``a``); a mistake video its anomaly-pooled feature, of the mistake class, and its
  normal-pooled one, of the normal class. Their cosine similarities to the text
  features of their classes, times a learnable ``logit_scale`` (initialised to
  ``1 / temperature``), are pulled by a KL divergence towards the same-class
  targets (the ActionCLIP-style KL term of the paper). Here the classes are the
  task's two prompts: row 0 (the task, normal) and row 1 (the mistake).
* **MIL loss** (:func:`mil_bce`): BCE on the mean of the top ``k`` probabilities,
  ``k = T // 16 + 1`` for a mistake video and 1 for a normal one.
* **Score smoothing at test time** (:func:`smooth_scores`): ``"slide"`` (the
  mean of each window of ``kappa`` scores starting at the segment, the sequence
  zero-padded at the end) or ``"fixed"`` (the mean of consecutive blocks of
  ``kappa``, zero-padded), as in the release.

What we had to choose: the release's sizes are for 1024-d I3D features and
512-d CLIP prompts; where ``D/2`` differs from the text width a learnable linear
map (no bias) takes the video features to the text width (an identity when they
agree). Padding is masked out of attention, normalisation, pooling and the MIL
top-k (the release pads with zeros and lets them in). The power and L2
normalisation follow the release: ``F.normalize`` with its default ``dim=1``,
which on a ``(B, T, C)`` context normalises each channel over time (here over
the valid steps). The attention scale is the release's ``1 / sqrt(dim_k)``, the
hidden width. Weights are Xavier-uniform in every linear and convolution layer
(the release's ``apply(weight_init)``), biases keep PyTorch's default (its
``bias.data.fill_`` is commented out). Defaults are the release's for UCF-Crime
(hidden 128, out 300, window 9, gamma 0.6, bias 0.2, power norm on, kernel 9,
dropout 0.1, temperature 0.09, sliding smoothing over 7).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import torch
from torch import nn
from torch.nn import functional as F

from timid.models.pel4vad.config import SMOOTHING, PEL4VADConfig
from timid.models.timid.torch_model import power_l2_over_time

CAS_SCALE = 10.0  # s in exp(s p) - 1 (the release's class-activation sharpness)
KL_TARGET_SCALE = 10.0  # targets softmax(10 * same_class) (the release's KL target)
TOPK_DIVISOR = 16  # k = T // 16 + 1 for a mistake video (the release's MIL)


class PEL4VADOutput(NamedTuple):
    probabilities: torch.Tensor  # (B, T) segment anomaly probabilities, 0 at padded steps
    video_features: torch.Tensor  # (B, T, D/2) features aligned with the text, 0 at padding


def valid_steps(lengths: torch.Tensor, steps: int) -> torch.Tensor:
    """``(B, T)`` boolean mask, True on the valid steps of each sequence."""
    return torch.arange(steps, device=lengths.device)[None, :] < lengths[:, None]


class DistanceAdjacency(nn.Module):
    """``G_ij = exp(-|w (i-j)^2 - b|)`` with learnable ``w`` and ``b``."""

    def __init__(self, gamma: float, bias: float) -> None:
        super().__init__()
        self.w = nn.Parameter(torch.tensor(float(gamma)))
        self.b = nn.Parameter(torch.tensor(float(bias)))

    def forward(self, steps: int, device=None) -> torch.Tensor:
        idx = torch.arange(steps, device=device, dtype=torch.float32)
        distance = (idx[:, None] - idx[None, :]).abs()
        return torch.exp(-torch.abs(self.w * distance ** 2 - self.b))


def window_mask(steps: int, window: int, device=None) -> torch.Tensor:
    """``(T, T)`` True where key j lies in the ``window`` steps centred on query i."""
    idx = torch.arange(steps, device=device)
    offset = idx[None, :] - idx[:, None]
    half = window // 2
    return (offset >= -half) & (offset < window - half)


class TemporalContextAggregation(nn.Module):
    """TCA: global and windowed attention, fused by ``sigmoid(alpha)``."""

    def __init__(self, config: PEL4VADConfig) -> None:
        super().__init__()
        self.config = config
        dim, hidden = config.feature_dim, config.hidden_dim
        self.heads, self.head_dim = config.heads, hidden // config.heads
        self.q, self.k, self.v = (nn.Linear(dim, hidden) for _ in range(3))
        self.o = nn.Linear(hidden, dim)
        self.alpha = nn.Parameter(torch.tensor(0.0))
        self.adjacency = DistanceAdjacency(config.gamma, config.bias)
        self.scale = 1.0 / math.sqrt(hidden)

    def forward(self, x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        batch, steps, _ = x.shape
        q, k, v = (proj(x).view(batch, steps, self.heads, self.head_dim).transpose(1, 2)
                   for proj in (self.q, self.k, self.v))
        energy = q @ k.transpose(-1, -2) * self.scale + self.adjacency(steps, x.device)
        keys = mask[:, None, None, :]
        global_ctx = self._attend(energy, keys, v)
        local_ctx = self._attend(energy, keys & window_mask(steps, self.config.window, x.device), v)
        alpha = torch.sigmoid(self.alpha)
        context = (alpha * global_ctx + (1 - alpha) * local_ctx).transpose(1, 2)
        context = context.reshape(batch, steps, -1)
        if self.config.power_norm:
            context = power_l2_over_time(context, mask)
        return self.o(context)

    @staticmethod
    def _attend(energy: torch.Tensor, allowed: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
        # A padded query has no allowed key; letting it see itself keeps the softmax finite.
        eye = torch.eye(energy.shape[-1], dtype=torch.bool, device=energy.device)
        allowed = allowed | (~allowed.any(-1, keepdim=True) & eye)
        return torch.softmax(energy.masked_fill(~allowed, float("-inf")), dim=-1) @ v


class PEL4VAD(nn.Module):
    """TCA -> point-wise projection -> causal Conv1d classifier; also the features for the text."""

    def __init__(self, config: PEL4VADConfig) -> None:
        super().__init__()
        self.config = config
        dim = config.feature_dim
        self.context = TemporalContextAggregation(config)
        self.norm = nn.LayerNorm(dim)
        # the release's point-wise Conv1d layers (kernel 1) as the Linear layers they equal
        # (forward and backward ~1.5x faster on CPU at the default sizes); same initial weights
        self.linear1 = nn.Linear(dim, dim // 2)
        self.linear2 = nn.Linear(dim // 2, config.out_dim)
        self.dropout = nn.Dropout(config.dropout)
        self.classifier = nn.Conv1d(config.out_dim, 1, kernel_size=config.kernel)
        self.to_text = (nn.Identity() if dim // 2 == config.text_dim
                        else nn.Linear(dim // 2, config.text_dim, bias=False))
        self.logit_scale = nn.Parameter(torch.tensor(math.log(1.0 / config.temperature)))
        for module in self.modules():
            if isinstance(module, (nn.Linear, nn.Conv1d)):
                nn.init.xavier_uniform_(module.weight)

    def forward(self, features: torch.Tensor, lengths: torch.Tensor) -> PEL4VADOutput:
        if features.dim() != 3 or features.shape[-1] != self.config.feature_dim:
            raise ValueError(f"features must be (B, T, {self.config.feature_dim}), "
                             f"got {tuple(features.shape)}")
        mask = valid_steps(lengths, features.shape[1])
        x = self.norm(features + self.context(features, mask)) * mask[..., None]
        video = self.dropout(F.gelu(self.linear1(x)))  # (B, T, D/2)
        embedded = self.dropout(F.gelu(self.linear2(video)))  # (B, T, out)
        probabilities = torch.sigmoid(self.classify(embedded.transpose(1, 2))) * mask
        return PEL4VADOutput(probabilities, video * mask[..., None])

    def classify(self, embedded: torch.Tensor) -> torch.Tensor:
        """Causal convolution: logits ``(B, T)`` of ``(B, out, T)``; step t sees t-kernel+1..t."""
        return self.classifier(F.pad(embedded, (self.config.kernel - 1, 0))).squeeze(1)


def mil_bce(probabilities: torch.Tensor, lengths: torch.Tensor,
            labels: torch.Tensor) -> torch.Tensor:
    """BCE on each video's top-k mean: ``k = T // 16 + 1`` for a mistake video, 1 for a normal."""
    pooled = []
    for row, length, label in zip(probabilities, lengths.tolist(), labels.tolist()):
        k = length // TOPK_DIVISOR + 1 if label else 1
        pooled.append(row[:length].topk(min(k, length)).values.mean())
    return F.binary_cross_entropy(torch.stack(pooled).clamp(1e-7, 1 - 1e-7),
                                  labels.to(probabilities.dtype))


def attention_pooled_features(probabilities: torch.Tensor, features: torch.Tensor,
                              lengths: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Anomaly- and normal-focused video features ``(B, F)`` each, from segment probabilities."""
    mask = valid_steps(lengths, probabilities.shape[1]).to(probabilities.dtype)
    anomaly = (torch.exp(CAS_SCALE * probabilities) - 1) * mask
    normal = (torch.exp(CAS_SCALE * (1 - probabilities)) - 1) * mask
    anomaly = anomaly / anomaly.sum(1, keepdim=True).clamp(min=1e-12)
    normal = normal / normal.sum(1, keepdim=True).clamp(min=1e-12)
    return (anomaly[..., None] * features).sum(1), (normal[..., None] * features).sum(1)


def prompt_alignment_loss(model: PEL4VAD, output: PEL4VADOutput, lengths: torch.Tensor,
                          labels: torch.Tensor, prompts: torch.Tensor) -> torch.Tensor:
    """The KL term of prompt-enhanced learning, with the prompts ``(2, D_text)`` as the classes."""
    anomaly, normal = attention_pooled_features(output.probabilities, output.video_features,
                                                lengths)
    mistake = labels.bool()
    video = torch.cat([anomaly, normal[mistake]])  # each video's foreground, a mistake's background
    classes = torch.cat([mistake.long(),
                         torch.zeros(int(mistake.sum()), dtype=torch.long, device=labels.device)])
    video = F.normalize(model.to_text(video), dim=-1)
    text = F.normalize(prompts[classes], dim=-1)
    logits = model.logit_scale.exp() * video @ text.T
    same = (classes[:, None] == classes[None, :]).to(logits.dtype)
    target = torch.softmax(KL_TARGET_SCALE * same, dim=1)
    return F.kl_div(torch.log_softmax(logits, dim=1), target, reduction="batchmean")


def smooth_scores(scores: torch.Tensor, kappa: int, mode: str) -> torch.Tensor:
    """Test-time smoothing of one video's ``(T,)`` scores (zero-padded at the end, as released)."""
    if mode == "none":
        return scores
    steps = scores.shape[0]
    if mode == "slide":
        padded = F.pad(scores, (0, kappa - 1))
        return padded.unfold(0, kappa, 1).mean(-1)[:steps]
    if mode == "fixed":
        padded = F.pad(scores, (0, (-steps) % kappa))
        return padded.view(-1, kappa).mean(-1).repeat_interleave(kappa)[:steps]
    raise ValueError(f"unknown smoothing {mode!r} (choose from: {', '.join(SMOOTHING)})")
