"""TIMID network: shapes, variants, padding masks, causality, prompt handling, and the
fidelity fixes (positional encoding only in the temporal block; the release switches),
each checked against a few lines of numpy."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch import nn

from timid.models.timid.config import VARIANTS, TIMIDConfig, variant_config
from timid.models.timid.torch_model import TIMID, joint_layer_norm, power_l2_normalise, sinusoidal_encoding, valid_mask


def make(variant="full", **kwargs):
    torch.manual_seed(0)
    config = TIMIDConfig(feature_dim=12, text_dim=6, hidden_dim=8, out_dim=10, **kwargs)
    return TIMID(variant_config(variant, config)).eval()


@pytest.mark.parametrize("variant", VARIANTS)
def test_shapes_for_every_variant(variant):
    model = make(variant)
    out = model(torch.randn(3, 7, 12), torch.tensor([7, 5, 2]), torch.randn(2, 6))
    assert out.logits.shape == (3, 7)
    width = 10 if model.semantic is None else (512 if variant.startswith("release") else 8)
    assert out.features.shape == (3, 7, width)
    assert torch.all(out.logits[1, 5:] == 0) and torch.all(out.features[2, 2:] == 0)
    assert torch.isfinite(out.logits).all()


@pytest.mark.parametrize("variant", VARIANTS)
def test_padding_does_not_change_valid_outputs(variant):
    model = make(variant)
    x, prompts = torch.randn(1, 6, 12), torch.randn(2, 6)
    alone = model(x, torch.tensor([6]), prompts)
    padded = torch.cat([x, 100 * torch.randn(1, 4, 12)], dim=1)
    batch = torch.cat([padded, torch.randn(1, 10, 12)])
    together = model(batch, torch.tensor([6, 10]), prompts)
    torch.testing.assert_close(together.logits[0, :6], alone.logits[0])
    torch.testing.assert_close(together.features[0, :6], alone.features[0])


def logits_before_and_after_changing_the_future(model):
    """Logits of a 9-step video, and of the same video with steps 5.. strongly perturbed."""
    x = torch.randn(1, 9, 12)
    changed = x.clone()
    changed[0, 5:] += 50 * torch.randn(4, 12)
    prompts = torch.randn(2, 6)
    return (model(x, torch.tensor([9]), prompts).logits,
            model(changed, torch.tensor([9]), prompts).logits)


@pytest.mark.parametrize("variant", ["full", "temporal_only"])  # release: its joint LayerNorm
def test_causal_stream_never_sees_the_future(variant):                # uses whole-video statistics
    model = make(variant)
    temporal = model.temporal
    with torch.no_grad():
        temporal.alpha.fill_(-1e4)  # sigmoid(alpha) = 0: only the causal stream remains
    a, b = logits_before_and_after_changing_the_future(model)
    torch.testing.assert_close(a[0, :5], b[0, :5])
    assert not torch.allclose(a[0, 5:], b[0, 5:])


def test_global_stream_sees_the_future():
    a, b = logits_before_and_after_changing_the_future(make())
    assert not torch.allclose(a[0, :5], b[0, :5])


def test_prompts_shared_or_per_video_agree_and_matter():
    model = make()
    x, lengths, prompts = torch.randn(2, 5, 12), torch.tensor([5, 4]), torch.randn(2, 6)
    shared = model(x, lengths, prompts).logits
    per_video = model(x, lengths, prompts.expand(2, 2, 6)).logits
    torch.testing.assert_close(shared, per_video)
    assert not torch.allclose(shared, model(x, lengths, torch.randn(2, 6)).logits)
    temporal_only = make("temporal_only")
    torch.testing.assert_close(temporal_only(x, lengths, prompts).logits,
                               temporal_only(x, lengths, torch.randn(2, 6)).logits)


def test_prior_matches_equation():
    model = make(gamma=0.5, beta=-1.0)
    prior = model.temporal.prior(4, "cpu")
    i, j = 3, 1
    assert prior[i, j].item() == pytest.approx(torch.exp(-torch.tensor(abs(0.5 * 4 - 1.0))).item())
    assert model.temporal.gamma.requires_grad and model.temporal.beta.requires_grad


def test_sinusoidal_encoding_values():
    pe = sinusoidal_encoding(3, 5)
    assert pe.shape == (3, 5)
    assert pe[0].tolist() == pytest.approx([0, 1, 0, 1, 0])
    assert pe[1, 0].item() == pytest.approx(torch.sin(torch.tensor(1.0)).item())
    assert valid_mask(torch.tensor([2, 0]), 3).tolist() == [[True, True, False], [False] * 3]


def test_bad_input_is_named():
    model = make()
    with pytest.raises(ValueError, match="features must be"):
        model(torch.randn(1, 4, 11), torch.tensor([4]), torch.randn(2, 6))
    with pytest.raises(ValueError, match="prompts must be"):
        model(torch.randn(1, 4, 12), torch.tensor([4]), torch.randn(3, 6))
    with pytest.raises(ValueError, match="unknown variant"):
        make("both")
    with pytest.raises(ValueError, match="unknown blocks"):
        TIMIDConfig(4, 4, blocks="both")


@pytest.mark.parametrize("variant", VARIANTS)
def test_gradients_reach_all_parameters(variant):
    model = make(variant).train()
    out = model(torch.randn(2, 6, 12), torch.tensor([6, 3]), torch.randn(2, 6))
    (out.logits.sum() + out.features.sum()).backward()
    missing = [n for n, p in model.named_parameters() if p.grad is None]
    assert not missing


# -- fidelity: positional encoding belongs to the temporal block ------------------------------

def constant_video_logits(variant):
    model = make(variant)
    video = torch.ones(1, 9, 12) * torch.linspace(-1, 1, 12)  # the same vector at every step
    return model(video, torch.tensor([9]), torch.randn(2, 6)).logits[0].detach().numpy()


def test_semantic_only_sees_no_order_a_constant_video_gets_constant_logits():
    for variant in ("semantic_only", "release_semantic_only"):
        logits = constant_video_logits(variant)
        assert np.ptp(logits) < 1e-6, variant


def test_temporal_block_adds_the_positional_encoding():
    assert np.ptp(constant_video_logits("full")) > 1e-3
    model = make("temporal_only")
    x, mask = torch.zeros(1, 5, 12), torch.ones(1, 5, dtype=torch.bool)
    position = np.arange(5)[:, None]
    angle = position / 10000 ** (np.arange(0, 12, 2) / 12)
    encoding = np.zeros((5, 12))
    encoding[:, 0::2], encoding[:, 1::2] = np.sin(angle), np.cos(angle)
    captured = {}
    model.temporal.qkv.register_forward_hook(lambda m, args, out: captured.update(x=args[0]))
    model.temporal(x, mask, causal=False)
    np.testing.assert_allclose(captured["x"][0].numpy(), encoding, atol=1e-6)


# -- fidelity: the authors' release switches ----------------------------------------------------

def test_release_prior_sign_matches_numpy():
    model = make("release", gamma=0.5, beta=3.0)
    prior = model.temporal.prior(4, "cpu").detach().numpy()
    d = (np.arange(4)[:, None] - np.arange(4)[None, :]) ** 2
    np.testing.assert_allclose(prior, np.exp(-np.abs(0.5 * d - 3.0)), rtol=1e-6)
    paper = make("full", gamma=0.5, beta=3.0).temporal.prior(4, "cpu").detach().numpy()
    np.testing.assert_allclose(paper, np.exp(-np.abs(0.5 * d + 3.0)), rtol=1e-6)


def test_power_l2_normalisation_matches_numpy():
    x = np.array([[4.0, -9.0, 0.0], [1.0, 1.0, -1.0]])
    powered = np.sign(x) * np.sqrt(np.abs(x))
    expected = powered / np.linalg.norm(powered, axis=-1, keepdims=True)
    np.testing.assert_allclose(power_l2_normalise(torch.tensor(x)).numpy(), expected, atol=1e-6)


def test_joint_layer_norm_over_valid_steps_and_channels_matches_numpy():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(2, 5, 3))
    lengths = torch.tensor([5, 3])
    out = joint_layer_norm(torch.tensor(x), valid_mask(lengths, 5)).numpy()
    for b, n in enumerate((5, 3)):
        valid = x[b, :n]
        np.testing.assert_allclose(out[b, :n], (valid - valid.mean()) / np.sqrt(valid.var() + 1e-5),
                                   atol=1e-6)
        assert np.all(out[b, n:] == 0)


def test_release_cross_attention_width_dropout_and_initialisation():
    model = make("release")
    assert model.semantic.q.out_features == 512 and model.classifier.in_features == 512
    assert sum(isinstance(m, nn.Dropout) for m in model.modules()) == 1  # in the projection only
    assert model.temporal.norm is None
    for layer in (m for m in model.modules() if isinstance(m, nn.Linear)):
        bound = np.sqrt(6 / (layer.in_features + layer.out_features))
        assert layer.weight.abs().max().item() <= bound + 1e-6
        assert torch.all(layer.bias == 0)
    paper = make("full")
    assert sum(isinstance(m, nn.Dropout) for m in paper.modules()) > 1


def test_release_temporal_only_head_is_a_causal_convolution():
    model = make("release_temporal_only")
    head = model.classifier
    assert isinstance(head.conv, nn.Conv1d) and head.kernel == 9
    z = torch.randn(1, 12, 10)
    weight, bias = head.conv.weight.detach().numpy()[0], head.conv.bias.item()  # (10, 9)
    padded = np.concatenate([np.zeros((8, 10)), z[0].numpy()])
    expected = [np.sum(padded[t:t + 9].T * weight) + bias for t in range(12)]
    np.testing.assert_allclose(head(z)[0, :, 0].detach().numpy(), expected, rtol=1e-5, atol=1e-5)


# -- devices, dtypes and degenerate inputs -------------------------------------------------------

def run_everywhere(model, x, lengths, prompts):
    """Offline, causal and streamed logits of ``model`` on one batch."""
    stream = model.stream(prompts)
    online = torch.stack([stream.push(x[:, t]) for t in range(x.shape[1])], dim=1)
    return model(x, lengths, prompts).logits, model(x, lengths, prompts, causal=True).logits, online


@pytest.mark.parametrize("variant", VARIANTS)
def test_every_tensor_the_network_makes_lives_on_its_inputs_device(variant):
    # the meta device holds no data, so a tensor made on the CPU by default beside it is an error
    model = make(variant).to("meta")
    x, lengths, prompts = (torch.empty(2, 5, 12, device="meta"),
                           torch.empty(2, dtype=torch.long, device="meta"), torch.empty(2, 6, device="meta"))
    assert all(out.device.type == "meta" for out in run_everywhere(model, x, lengths, prompts))


@pytest.mark.parametrize("variant", VARIANTS)
def test_the_network_runs_in_bfloat16_close_to_float32(variant):
    torch.manual_seed(1)
    x, lengths, prompts = torch.randn(2, 20, 12), torch.tensor([20, 20]), torch.randn(2, 6)
    with torch.no_grad():
        single = run_everywhere(make(variant), x, lengths, prompts)
        half = run_everywhere(make(variant).to(torch.bfloat16), x.bfloat16(), lengths, prompts.bfloat16())
    for want, got in zip(single, half):
        assert got.dtype == torch.bfloat16
        torch.testing.assert_close(got.float(), want, atol=0.15, rtol=0.05)


@pytest.mark.parametrize("variant", VARIANTS)
def test_a_video_without_steps_gets_zero_logits_and_leaves_the_batch_alone(variant):
    model = make(variant)
    torch.manual_seed(2)
    x, prompts = torch.randn(2, 6, 12, requires_grad=True), torch.randn(2, 6)
    for causal in (False, True):
        both = model(x, torch.tensor([6, 0]), prompts, causal=causal)
        alone = model(x[:1], torch.tensor([6]), prompts, causal=causal)
        assert torch.all(both.logits[1] == 0) and torch.all(both.features[1] == 0)
        torch.testing.assert_close(both.logits[:1], alone.logits)
        (grad,) = torch.autograd.grad(both.logits.sum(), x)
        assert torch.isfinite(grad).all() and torch.all(grad[1] == 0)


def test_bad_lengths_are_named():
    with pytest.raises(ValueError, match=r"lengths must be \(2,\), got \(3,\)"):
        make()(torch.randn(2, 4, 12), torch.tensor([4, 4, 4]), torch.randn(2, 6))


def test_a_step_with_every_channel_equal_normalises_to_zero_not_nan():
    x = torch.full((1, 3, 4), 2.5)  # variance 0: the epsilon alone keeps the division finite
    mask = torch.ones(1, 3, dtype=torch.bool)
    for causal in (False, True):
        assert torch.all(joint_layer_norm(x, mask, causal=causal) == 0)


def test_causal_joint_norm_by_hand_on_one_channel():
    # steps 1, 3, 8: the mean and variance of 1 / 1, 3 / 1, 3, 8 are 1, 0 / 2, 1 / 4, 26/3
    got = joint_layer_norm(torch.tensor([[[1.0], [3.0], [8.0]]]), torch.ones(1, 3, dtype=torch.bool),
                           causal=True)[0, :, 0]
    want = [0.0, 1 / np.sqrt(1 + 1e-5), 4 / np.sqrt(26 / 3 + 1e-5)]
    np.testing.assert_allclose(got.numpy(), want, rtol=1e-6)


def test_the_stream_normalises_a_constant_step_to_zero_as_the_causal_mode_does():
    # with the merge switched off, the block's input minus the positional encoding reaches the
    # joint normalisation as it is: a video of (1 - PE) is 1 on every channel there
    model = make("release")
    with torch.no_grad():
        model.temporal.merge.weight.zero_()
        model.temporal.merge.bias.zero_()
    x, prompts = (1 - sinusoidal_encoding(6, 12))[None], torch.randn(2, 6)
    with torch.no_grad():
        _, causal, online = run_everywhere(model, x, torch.tensor([6]), prompts)
    assert torch.isfinite(online).all()
    torch.testing.assert_close(online, causal)
    assert torch.allclose(causal, causal[0, :1], atol=1e-6)  # every step the same zero input


def test_the_stream_grows_its_cache_past_its_first_capacity():
    # 40 steps with 4-wide heads: the key/value buffers of 16 steps double twice
    model = make("full", heads=2)
    assert model.temporal.head_dim == 4
    torch.manual_seed(4)
    x, prompts = torch.randn(2, 40, 12), torch.randn(2, 6)
    with torch.no_grad():
        _, causal, online = run_everywhere(model, x, torch.tensor([40, 40]), prompts)
    torch.testing.assert_close(online, causal, rtol=1e-4, atol=1e-5)


def test_the_two_streams_start_equally_weighted_and_extra_dropout_is_a_switch():
    model = make("full")
    assert torch.sigmoid(model.temporal.alpha).item() == 0.5
    for extra in (True, False):
        model = make("full", extra_dropout=extra, dropout=0.3)
        for block in (model.temporal, model.semantic):
            assert isinstance(block.dropout, nn.Dropout if extra else nn.Identity)
        if extra:
            assert model.temporal.dropout.p == model.semantic.dropout.p == 0.3
