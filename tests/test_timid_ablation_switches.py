"""The book's two ablation switches of TIMID's temporal block: no distance prior, no causal stream."""

from __future__ import annotations

import torch

from timid.models.timid.config import TIMIDConfig, variant_config
from timid.models.timid.torch_model import TIMID


def network(variant: str) -> TIMID:
    torch.manual_seed(0)
    return TIMID(variant_config(variant, TIMIDConfig(feature_dim=8, text_dim=4, dropout=0.0))).eval()


def logits(model: TIMID, features: torch.Tensor) -> torch.Tensor:
    with torch.no_grad():
        return model(features, torch.tensor([features.shape[1]]), torch.randn(2, 4,
                     generator=torch.Generator().manual_seed(1))).logits


def test_switched_off_parts_have_no_parameters_and_the_full_model_uses_them():
    assert network("no_prior").temporal.gamma is None and network("no_prior").temporal.beta is None
    assert network("no_causal").temporal.alpha is None
    features = torch.randn(1, 7, 8, generator=torch.Generator().manual_seed(2))
    model = network("full")
    before = logits(model, features)
    with torch.no_grad():
        model.temporal.gamma.fill_(2.0)
        model.temporal.alpha.fill_(-4.0)
    assert not torch.allclose(before, logits(model, features))
    for variant in ("no_prior", "no_causal"):
        assert logits(network(variant), features).shape == (1, 7)
