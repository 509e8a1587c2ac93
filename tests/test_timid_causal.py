"""TIMID's causal mode: offline (masked) against the network re-run on every prefix, online against both.

The references run the ordinary network (no causal code) on each prefix ``0..t`` and keep step
``t``. With per-step normalisations that is the causal mode itself: over a prefix, the newest
step's global attention sees exactly what its causal one sees. With the release's normalisations
over time the earlier steps of a re-run prefix see their own future inside it, so there the
reference is the re-run of the network whose global stream has weight 0 (``alpha = -inf``). Where
a layer after the context's L2 normalisation over time reads earlier steps (the semantic block's
joint normalisation, the temporal-only head), a re-run normalises those steps again with the
newest norms while the causal mode keeps each step as it came: those variants are checked against
the stream and for ignoring the future.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from timid.data import LoadedVideo
from timid.models.base import MistakeModel
from timid.models.timid.config import VARIANTS, TIMIDConfig, variant_config
from timid.models.timid.lightning_model import TIMIDModule
from timid.models.timid.torch_model import TIMID, joint_layer_norm, valid_mask

STEPS, DIM, TEXT = 23, 24, 8


def config(variant: str) -> TIMIDConfig:
    return variant_config(variant, TIMIDConfig(DIM, TEXT, hidden_dim=16, out_dim=12))


def network(variant: str) -> TIMID:
    torch.manual_seed(0)
    net = TIMID(config(variant)).eval()
    if net.temporal is not None and net.temporal.alpha is not None:
        with torch.no_grad():
            net.temporal.alpha.fill_(0.8)  # both streams weigh in
    return net


def prefix_rerun(net, x, prompts):
    """Step t of the ordinary network run on x[:, :t+1], for every t."""
    with torch.no_grad():
        return torch.stack([net(x[:, :t + 1], torch.full((len(x),), t + 1), prompts).logits[:, -1]
                            for t in range(x.shape[1])], dim=1)


def causal_logits(net, x, prompts):
    with torch.no_grad():
        return net(x, torch.full((len(x),), x.shape[1]), prompts, causal=True).logits


@pytest.fixture
def inputs():
    gen = torch.Generator().manual_seed(1)
    return torch.randn(3, STEPS, DIM, generator=gen), torch.randn(2, TEXT, generator=gen)


PER_STEP_NORM = [v for v in VARIANTS if not (config(v).joint_norm or config(v).context_norm)]
KEEPS_STEPS_AS_THEY_CAME = [v for v in VARIANTS if config(v).context_norm
                            and config(v).blocks != "semantic_only"]


@pytest.mark.parametrize("variant", PER_STEP_NORM)
def test_causal_mode_equals_the_network_rerun_on_each_prefix(variant, inputs):
    x, prompts = inputs
    net = network(variant)
    torch.testing.assert_close(causal_logits(net, x, prompts), prefix_rerun(net, x, prompts),
                               rtol=1e-4, atol=1e-5)


@pytest.mark.parametrize("variant", [v for v in VARIANTS if v not in KEEPS_STEPS_AS_THEY_CAME])
def test_causal_mode_equals_the_rerun_of_the_network_without_its_global_stream(variant, inputs):
    x, prompts = inputs
    net = network(variant)
    causal = causal_logits(net, x, prompts)
    if net.temporal is not None and net.temporal.alpha is not None:
        with torch.no_grad():
            net.temporal.alpha.fill_(-1e4)  # sigmoid(alpha) = 0: the causal stream alone
    torch.testing.assert_close(causal, prefix_rerun(net, x, prompts), rtol=1e-4, atol=1e-5)


@pytest.mark.parametrize("variant", VARIANTS)
def test_the_stream_equals_the_causal_mode(variant, inputs):
    x, prompts = inputs
    net = network(variant)
    stream = net.stream(prompts)
    online = torch.stack([stream.push(x[:, t]) for t in range(STEPS)], dim=1)
    torch.testing.assert_close(online, causal_logits(net, x, prompts), rtol=1e-4, atol=1e-5)


@pytest.mark.parametrize("variant", ["full", "release", "release_temporal_only"])
def test_the_future_changes_the_full_model_but_not_the_causal_mode(variant, inputs):
    x, prompts = inputs
    net, lengths = network(variant), torch.full((3,), STEPS)
    changed = x.clone()
    changed[:, 15:] += 3.0
    torch.testing.assert_close(causal_logits(net, x, prompts)[:, :15],
                               causal_logits(net, changed, prompts)[:, :15], rtol=1e-4, atol=1e-5)
    with torch.no_grad():
        moved = net(x, lengths, prompts).logits[:, :15] - net(changed, lengths, prompts).logits[:, :15]
    assert moved.abs().max() > 1e-3


def test_causal_mode_keeps_padding_masked(inputs):
    x, prompts = inputs
    net = network("release")
    with torch.no_grad():
        padded = net(x, torch.tensor([STEPS, 11, 5]), prompts, causal=True).logits
    torch.testing.assert_close(padded[2, :5], causal_logits(net, x[2:, :5], prompts)[0],
                               rtol=1e-4, atol=1e-5)
    assert (padded[1, 11:] == 0).all() and (padded[2, 5:] == 0).all()


def test_causal_joint_norm_uses_the_statistics_of_the_steps_so_far():
    x = np.random.default_rng(3).normal(2.0, 3.0, size=(2, 6, 5))
    lengths = torch.tensor([6, 4])
    got = joint_layer_norm(torch.tensor(x, dtype=torch.float32), valid_mask(lengths, 6), causal=True)
    for b, n in enumerate(lengths.tolist()):
        for t in range(n):
            past = x[b, :t + 1]
            want = (x[b, t] - past.mean()) / np.sqrt(past.var() + 1e-5)
            np.testing.assert_allclose(got[b, t].numpy(), want, rtol=1e-4, atol=1e-5)
        assert (got[b, n:] == 0).all()


def test_module_stream_standardises_and_fuses_crops_as_scoring_does():
    rng = np.random.default_rng(0)
    stats = (rng.normal(size=DIM).astype(np.float32), rng.uniform(0.5, 2, DIM).astype(np.float32))
    torch.manual_seed(0)
    module = TIMIDModule(config("full"), task="mutex", feature_stats=stats,
                         prompts=rng.normal(size=(2, TEXT)).astype(np.float32)).eval()
    features = rng.normal(size=(2, 9, DIM)).astype(np.float32)  # two crops
    video = LoadedVideo("v", -1, features)
    offline = module.score_causal(video)
    stream = module.causal_stream()
    np.testing.assert_allclose([stream.push(features[:, t]) for t in range(9)], offline,
                               rtol=1e-5, atol=1e-6)
    # by hand, as the authors' test fuses crops: the sigmoid of the crops' mean logit of the
    # causal network on standardised input (not the mean of the crops' sigmoids)
    with torch.no_grad():
        x = (torch.as_tensor(features) - torch.as_tensor(stats[0])) / torch.as_tensor(stats[1])
        logits = module.model(x, torch.full((2,), 9), module.prompts, causal=True).logits.numpy()
    np.testing.assert_allclose(offline, 1 / (1 + np.exp(-logits.mean(0))), rtol=1e-6)
    assert np.abs(offline - (1 / (1 + np.exp(-logits))).mean(0)).max() > 1e-5
    # the interface's default, a re-run on every prefix, gives the same for this per-step-norm model
    np.testing.assert_allclose(MistakeModel.score_causal(module, video), offline, rtol=1e-5,
                               atol=1e-6)
    assert not np.allclose(offline, module.score_video(video))
