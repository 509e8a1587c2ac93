"""The recipe's sparsity weight reaches TIMID's training step; at 0 the loss is the paper's."""

from __future__ import annotations

import dataclasses

import pytest
import torch
from test_data import BACKBONE, ENCODER, make_feature_tree

from timid.data import VideoDataModule, load_training_data
from timid.models import get_model
from timid.models.timid.loss import sparsity
from timid.profiles import get_profile


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    root = tmp_path_factory.mktemp("sparsity")
    make_feature_tree(root, dim=16, text_dim=8)
    return load_training_data("synth", "mutex", BACKBONE, ENCODER, root)


def step(data, **recipe):
    """The module (eval mode: no dropout, so calls agree), its batch, what it logged and the
    loss of one training step."""
    torch.manual_seed(0)
    settings = dataclasses.replace(get_profile("tiny").train, **recipe)
    module = get_model("timid").from_data(data, settings, "full").eval()
    logged = {}
    module.log = lambda name, value, **kwargs: logged.__setitem__(name, value)
    batch = next(iter(VideoDataModule(data, 8, 200).train_dataloader()))
    return module, batch, logged, module.training_step(batch, 0)


def test_the_papers_loss_logs_no_sparsity(data):
    _, _, logged, _ = step(data)
    assert "train/sparsity" not in logged and {"train/bce", "train/contrastive"} <= set(logged)


def test_a_sparsity_weight_adds_its_term_to_the_step(data):
    _, _, _, paper = step(data)
    module, batch, logged, total = step(data, sparsity_weight=0.5)
    assert batch["labels"].any()
    expected = sparsity(module(batch["features"], batch["lengths"]).logits, batch["lengths"],
                        batch["labels"])
    assert logged["train/sparsity"].item() == pytest.approx(expected.item(), rel=1e-5)
    assert total.item() == pytest.approx(paper.item() + 0.5 * expected.item(), rel=1e-5)
