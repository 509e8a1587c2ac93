"""TIMID network: shapes, variants, padding masks, causality, prompt handling, and the
fidelity fixes (positional encoding only in the temporal block; the release switches),
each checked against a few lines of numpy."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch import nn

from timid.models.timid.config import VARIANTS, TIMIDConfig, variant_config
from timid.models.timid.torch_model import TIMID, joint_layer_norm, power_l2_over_time, sinusoidal_encoding, valid_mask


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


def test_power_l2_normalisation_runs_over_time_as_the_release_does():
    # src/layers.py: sqrt(relu(c)) - sqrt(relu(-c)), then F.normalize(c) with its default dim=1,
    # on a (B, T, C) context: each channel unit-norm over the (valid) steps
    x = np.array([[[4.0, -9.0, 0.0], [1.0, 1.0, -1.0], [-16.0, 0.25, 9.0]],
                  [[1.0, 2.0, 3.0], [-4.0, 0.0, 1.0], [50.0, -50.0, 50.0]]])
    lengths = torch.tensor([3, 2])

    def release(c):
        c = np.sqrt(np.maximum(c, 0)) - np.sqrt(np.maximum(-c, 0))
        return c / np.maximum(np.linalg.norm(c, axis=0, keepdims=True), 1e-12)

    got = power_l2_over_time(torch.tensor(x), valid_mask(lengths, 3)).numpy()
    causal = power_l2_over_time(torch.tensor(x), valid_mask(lengths, 3), causal=True).numpy()
    for b, n in enumerate((3, 2)):
        np.testing.assert_allclose(got[b, :n], release(x[b, :n]), atol=1e-6)
        for t in range(n):  # causal: step t as the release normalises the prefix 0..t
            np.testing.assert_allclose(causal[b, t], release(x[b, :t + 1])[-1], atol=1e-6)
        assert np.all(got[b, n:] == 0) and np.all(causal[b, n:] == 0)
    per_step = release(x[0].T).T  # the normalisation this replaces: each step unit-norm
    assert np.abs(got[0] - per_step).max() > 0.1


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


def test_release_cross_attention_width_dropout_and_norms():
    model = make("release")
    assert model.semantic.q.out_features == 512 and model.classifier.in_features == 512
    # src/modules.py: dropout1(gelu(linear1(x))), dropout2(gelu(linear2(x))), and no other dropout
    assert [type(m) for m in model.temporal.project] == [nn.Linear, nn.GELU, nn.Dropout] * 2
    assert sum(isinstance(m, nn.Dropout) for m in model.modules()) == 2
    assert model.temporal.project[2].p == model.temporal.project[5].p == 0.2
    # a per-step LayerNorm in the temporal block, the joint one in the semantic block
    assert isinstance(model.temporal.norm, nn.LayerNorm) and model.semantic.norm is None
    paper = make("full")
    assert sum(isinstance(m, nn.Dropout) for m in paper.modules()) > 2
    assert isinstance(paper.temporal.project[-1], nn.Linear)
    assert isinstance(paper.semantic.norm, nn.LayerNorm)


def test_release_semantic_block_normalises_over_the_whole_video_as_the_release_does():
    # src/model.py: F.layer_norm(context + Q, context.size()[1:]), over the steps and channels
    model = make("release")
    z, prompts = torch.randn(2, 5, 10), torch.randn(2, 6)
    mask = valid_mask(torch.tensor([5, 3]), 5)
    with torch.no_grad():
        got = model.semantic(z, prompts, mask).numpy()
        q = model.semantic.q(z).numpy()
        k, v = model.semantic.k(prompts).numpy(), model.semantic.v(prompts).numpy()
    energy = q @ k.T / np.sqrt(512)
    weights = np.exp(energy - energy.max(-1, keepdims=True))
    residual = weights / weights.sum(-1, keepdims=True) @ v + q
    for b, n in enumerate((5, 3)):
        valid = residual[b, :n]
        np.testing.assert_allclose(got[b, :n], (valid - valid.mean()) / np.sqrt(valid.var() + 1e-5),
                                   rtol=1e-4, atol=1e-5)


def xavier_bound(fan_in, fan_out):
    return np.sqrt(6 / (fan_in + fan_out))


def test_release_xavier_reaches_only_the_layers_built_before_its_apply_and_no_bias():
    # src/model.py: XEncoder (q, k, v, o of the temporal context, linear1, linear2) and the Conv1d
    # classifier exist when self.apply(weight_init) runs; the cross-attention, out_proj and the
    # semantic-only linear map are built after it; weight_init leaves every bias alone
    torch.manual_seed(0)
    width, hidden, out = 96, 32, 40
    config = TIMIDConfig(feature_dim=width, text_dim=24, hidden_dim=hidden, out_dim=out)

    def spread(weight, fan_in, fan_out):
        """The weights' std over the Xavier-uniform std, bound / sqrt(3)."""
        return weight.detach().numpy().std() / (xavier_bound(fan_in, fan_out) / np.sqrt(3))

    full = TIMID(variant_config("release", config))
    temporal = full.temporal
    for chunk in temporal.qkv.weight.chunk(3):  # Q, K, V: each its own (hidden x width) layer
        assert abs(spread(chunk, width, hidden) - 1) < 0.08
    for layer in (temporal.merge, temporal.project[0], temporal.project[3]):
        assert abs(spread(layer.weight, layer.in_features, layer.out_features) - 1) < 0.08
    default_init = [full.semantic.q, full.semantic.k, full.semantic.v, full.classifier]
    for layer in default_init:  # PyTorch's kaiming_uniform(a=sqrt(5)): bound 1 / sqrt(fan_in)
        bound = 1 / np.sqrt(layer.in_features)
        assert layer.weight.abs().max().item() <= bound
        assert abs(layer.weight.detach().numpy().std() / (bound / np.sqrt(3)) - 1) < 0.15
    # the default bias, uniform(-1 / sqrt(fan_in), 1 / sqrt(fan_in)): |b| sqrt(fan_in) has mean 1/2
    scaled = np.concatenate([layer.bias.detach().numpy() * np.sqrt(layer.in_features)
                             for layer in full.modules() if isinstance(layer, nn.Linear)])
    assert np.abs(scaled).max() <= 1 and abs(np.abs(scaled).mean() - 0.5) < 0.05
    head = TIMID(variant_config("release_temporal_only", config)).classifier.conv
    assert abs(spread(head.weight, out * 3, 3) - 1) < 0.15 and head.bias.item() != 0
    semantic_only = TIMID(variant_config("release_semantic_only", config)).linear_time
    bound = 1 / np.sqrt(width)
    assert semantic_only.weight.abs().max().item() <= bound


def test_release_temporal_only_head_is_a_causal_convolution():
    model = make("release_temporal_only")
    head = model.classifier
    assert isinstance(head.conv, nn.Conv1d) and head.kernel == 3  # the release's t_step
    z = torch.randn(1, 12, 10)
    weight, bias = head.conv.weight.detach().numpy()[0], head.conv.bias.item()  # (10, 3)
    padded = np.concatenate([np.zeros((2, 10)), z[0].numpy()])
    expected = [np.sum(padded[t:t + 3].T * weight) + bias for t in range(12)]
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
    # with the queries and values of the semantic block switched off, Context + Q is 0 on every
    # channel of every step: the joint normalisation sees no variance at all
    model = make("release")
    with torch.no_grad():
        for layer in (model.semantic.q, model.semantic.v):
            layer.weight.zero_()
            layer.bias.zero_()
    x, prompts = torch.randn(1, 6, 12), torch.randn(2, 6)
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
