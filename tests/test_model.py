"""TIMID network: shapes, variants, padding masks, causality, prompt handling."""

from __future__ import annotations

import pytest
import torch

from timid.model import TIMID, VARIANTS, sinusoidal_encoding, valid_mask


def make(variant="full", **kwargs):
    torch.manual_seed(0)
    return TIMID(feature_dim=12, text_dim=6, hidden_dim=8, out_dim=10, variant=variant,
                 **kwargs).eval()


@pytest.mark.parametrize("variant", VARIANTS)
def test_shapes_for_every_variant(variant):
    model = make(variant)
    out = model(torch.randn(3, 7, 12), torch.tensor([7, 5, 2]), torch.randn(2, 6))
    assert out.logits.shape == (3, 7)
    assert out.features.shape == (3, 7, 8 if variant != "temporal_only" else 10)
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


def test_causal_stream_never_sees_the_future():
    model = make()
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
        TIMID(4, 4, variant="both")


def test_gradients_reach_all_parameters():
    model = make().train()
    out = model(torch.randn(2, 6, 12), torch.tensor([6, 3]), torch.randn(2, 6))
    (out.logits.sum() + out.features.sum()).backward()
    missing = [n for n, p in model.named_parameters() if p.grad is None]
    assert not missing
