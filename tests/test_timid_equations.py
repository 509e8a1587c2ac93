"""TIMID's forward pass against the paper's equations, written again in numpy on a 3-step input.

The network gets fixed random weights (every bias, LayerNorm scale and the prior's gamma, beta and
alpha away from their defaults, so that dropping any term changes the output); the numpy version
below follows the paper's section "VAD architecture for Temporal Mistake Detection" line by line,
and the switches of the authors' release (:mod:`timid.models.timid.config`) for its variants.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from timid.models.timid.config import RELEASE, VARIANTS, TIMIDConfig, variant_config
from timid.models.timid.torch_model import TIMID

D, TEXT, HIDDEN, OUT = 4, 3, 4, 6


def make(variant="full", heads=1):
    torch.manual_seed(0)
    config = TIMIDConfig(feature_dim=D, text_dim=TEXT, hidden_dim=HIDDEN, out_dim=OUT, heads=heads)
    model = TIMID(variant_config(variant, config)).eval()
    with torch.no_grad():
        for name, param in model.named_parameters():
            if name.endswith(("bias", "norm.weight")):  # xavier init zeroes the biases: not here
                param.copy_(torch.randn_like(param) * 0.5 + (1.0 if name.endswith("norm.weight") else 0))
        for name, value in (("gamma", 0.3), ("beta", -0.4), ("alpha", 0.7)):
            if model.temporal is not None and getattr(model.temporal, name) is not None:
                getattr(model.temporal, name).fill_(value)  # a switched-off term has none
    return model


def weights(model):
    return {name: value.detach().double().numpy() for name, value in model.state_dict().items()}


def linear(w, name, x):
    return x @ w[f"{name}.weight"].T + w[f"{name}.bias"]


def layer_norm(w, name, x):
    mean, var = x.mean(-1, keepdims=True), x.var(-1, keepdims=True)
    return (x - mean) / np.sqrt(var + 1e-5) * w[f"{name}.weight"] + w[f"{name}.bias"]


def softmax(e):
    e = np.exp(e - e.max(-1, keepdims=True))
    return e / e.sum(-1, keepdims=True)


def positional_encoding(steps, dim):
    """PE(t, 2i) = sin(t / 10000^(2i/D)), PE(t, 2i+1) = cos(t / 10000^(2i/D))."""
    pe = np.zeros((steps, dim))
    for t in range(steps):
        for i in range(0, dim, 2):
            pe[t, i] = math.sin(t / 10000 ** (i / dim))
            if i + 1 < dim:
                pe[t, i + 1] = math.cos(t / 10000 ** (i / dim))
    return pe


def gelu(x):
    return 0.5 * x * (1 + np.vectorize(math.erf)(x / math.sqrt(2)))


def power_l2(c):
    """Release (``src/layers.py``): ``sqrt(relu(c)) - sqrt(relu(-c))``, then ``F.normalize``'s
    default ``dim=1`` of a ``(B, T, C)`` context: each channel unit-norm over the steps."""
    c = np.sqrt(np.maximum(c, 0)) - np.sqrt(np.maximum(-c, 0))
    return c / np.maximum(np.linalg.norm(c, axis=0, keepdims=True), 1e-12)


def joint_norm(z):
    """Release (``src/model.py``): ``F.layer_norm(x, x.size()[1:])``, over all steps and
    channels of the video, no affine."""
    return (z - z.mean()) / np.sqrt(z.var() + 1e-5)


def distance_prior(w, steps, release):
    """G_ij = exp(-|gamma (i - j)^2 + beta|) (the release's has - beta)."""
    gamma, beta = float(w["temporal.gamma"]), float(w["temporal.beta"])
    i = np.arange(steps)
    sign = -1 if release else 1
    return np.exp(-np.abs(gamma * (i[:, None] - i[None, :]) ** 2 + sign * beta))


def temporal_context(w, x, heads, release, prior=True, causal=True):
    """The temporal block; ``prior`` off: E = QK^T / sqrt(d_k); ``causal`` off: the global stream only."""
    steps = len(x)
    x = x + positional_encoding(steps, D)  # X + PE
    q, k, v = np.split(linear(w, "temporal.qkv", x), 3, axis=-1)
    g = distance_prior(w, steps, release) if prior else 0.0
    lower = np.tril(np.ones((steps, steps), dtype=bool))  # D: no attention to future frames
    fused = []
    for h in np.split(np.arange(HIDDEN), heads):
        energy = q[:, h] @ k[:, h].T / math.sqrt(len(h)) + g  # E = QK^T / sqrt(d_k) + G
        global_ctx = softmax(energy) @ v[:, h]
        if not causal:
            fused.append(global_ctx)
            continue
        local_ctx = softmax(np.where(lower, energy, -np.inf)) @ v[:, h]
        weight = 1 / (1 + math.exp(-float(w["temporal.alpha"])))
        fused.append(weight * global_ctx + (1 - weight) * local_ctx)
    context = np.concatenate(fused, -1)
    if release:
        context = power_l2(context)
    z = layer_norm(w, "temporal.norm", x + linear(w, "temporal.merge", context))  # per step
    z = linear(w, "temporal.project.3", gelu(linear(w, "temporal.project.0", z)))
    return gelu(z) if release else z  # the release: GELU (and dropout) after linear2 too


def reference_logits(model, features, prompts, variant="full", heads=1):
    """Segment logits of one video ``(T, D)`` with the prompt pair ``(2, TEXT)``."""
    w = weights(model)
    release = variant.startswith("release")
    if variant.endswith("semantic_only"):
        z = linear(w, "linear_time", features)  # no temporal block, no positional encoding
    else:
        z = temporal_context(w, features, heads, release, prior=variant != "no_prior",
                             causal=variant != "no_causal")
    if variant.endswith("temporal_only"):
        if not release:
            return linear(w, "classifier", z)[:, 0]
        kernel = w["classifier.conv.weight"][0]  # (F, k): step t reads steps t-k+1 .. t
        padded = np.concatenate([np.zeros((kernel.shape[1] - 1, z.shape[1])), z])
        return np.array([(padded[t:t + kernel.shape[1]].T * kernel).sum() for t in range(len(z))]) \
            + w["classifier.conv.bias"][0]
    q = linear(w, "semantic.q", z)
    k, v = linear(w, "semantic.k", prompts), linear(w, "semantic.v", prompts)
    context = softmax(q @ k.T / math.sqrt(q.shape[-1])) @ v
    # Z_sem = LayerNorm(Context + Q); the release's over the whole video
    z = joint_norm(context + q) if release else layer_norm(w, "semantic.norm", context + q)
    return linear(w, "classifier", z)[:, 0]


def three_steps():
    rng = np.random.default_rng(7)
    return rng.normal(size=(3, D)), rng.normal(size=(2, TEXT))


@pytest.mark.parametrize("variant", VARIANTS)
def test_forward_pass_matches_the_papers_equations_in_numpy(variant):
    model = make(variant)
    features, prompts = three_steps()
    got = model(torch.tensor(features[None], dtype=torch.float32), torch.tensor([3]),
                torch.tensor(prompts, dtype=torch.float32)).logits[0]
    want = reference_logits(model, features, prompts, variant)
    np.testing.assert_allclose(got.detach().double().numpy(), want, rtol=1e-4, atol=1e-5)


def test_two_heads_split_the_hidden_size():
    model = make(heads=2)
    features, prompts = three_steps()
    got = model(torch.tensor(features[None], dtype=torch.float32), torch.tensor([3]),
                torch.tensor(prompts, dtype=torch.float32)).logits[0]
    np.testing.assert_allclose(got.detach().double().numpy(), reference_logits(model, features, prompts, heads=2),
                               rtol=1e-4, atol=1e-5)


def test_each_term_of_the_equations_matters_on_this_input():
    """The reference separates the candidates: dropping a term moves the logits well beyond the
    comparisons' tolerance (atol 1e-5 + rtol 1e-4 of logits below 1: at most 1.1e-4)."""
    model = make()
    features, prompts = three_steps()
    want = reference_logits(model, features, prompts)
    no_pe = reference_logits(model, features - positional_encoding(3, D), prompts)
    assert np.abs(want - no_pe).max() > 1e-2
    assert RELEASE["prior_sign"] == -1 and RELEASE["context_norm"] and RELEASE["joint_norm"]
    assert RELEASE["output_gelu"] and RELEASE["head_kernel"] == 3
    for switched_off in ("no_prior", "no_causal"):  # the full model's weights without that term
        assert np.abs(want - reference_logits(model, features, prompts, switched_off)).max() > 1e-3
    with torch.no_grad():
        model.temporal.alpha.fill_(-0.7)
    assert np.abs(want - reference_logits(model, features, prompts)).max() > 1e-2


@pytest.mark.parametrize("variant", VARIANTS)
@settings(max_examples=40)
@given(length=st.integers(1, 6), pad=st.integers(1, 5), scale=st.floats(0.0, 1e3), seed=st.integers(0, 2 ** 16))
def test_padding_never_changes_valid_outputs(variant, length, pad, scale, seed):
    model = make(variant)
    generator = torch.Generator().manual_seed(seed)
    x = torch.randn(1, length, D, generator=generator)
    prompts = torch.randn(2, TEXT, generator=generator)
    alone = model(x, torch.tensor([length]), prompts)
    padded = torch.cat([x, scale * torch.randn(1, pad, D, generator=generator)], dim=1)
    other = torch.randn(1, length + pad, D, generator=generator)
    together = model(torch.cat([padded, other]), torch.tensor([length, length + pad]), prompts)
    torch.testing.assert_close(together.logits[0, :length], alone.logits[0], rtol=1e-4, atol=1e-5)
    torch.testing.assert_close(together.features[0, :length], alone.features[0], rtol=1e-4, atol=1e-5)
    assert torch.all(together.logits[0, length:] == 0) and torch.all(together.features[0, length:] == 0)
