"""Shared pieces of the predict, monitor and scaling benchmarks: TIMID at the default profile's sizes.

Speed does not depend on the weights, so the model is untrained (seeded); its checkpoint names
the default backbone as one written by ``timid train`` does.
"""

from __future__ import annotations

import sys
from pathlib import Path

import lightning as L
import numpy as np
import pytest
import torch

from timid.features.cache import backbone_for
from timid.models.timid.config import TIMIDConfig
from timid.models.timid.lightning_model import TIMIDModule
from timid.profiles import get_profile

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # test_features_support

DEFAULT = get_profile("default")
TEXT_DIM = 384  # MiniLM prompts


def default_timid(feature_dim: int, feature_meta: dict | None = None) -> TIMIDModule:
    """An untrained TIMID with the default profile's network sizes."""
    L.seed_everything(0, verbose=False)
    train = DEFAULT.train
    config = TIMIDConfig(feature_dim, TEXT_DIM, hidden_dim=train.hidden_dim,
                         out_dim=train.out_dim, heads=train.heads)
    prompts = np.random.default_rng(0).normal(size=(2, TEXT_DIM)).astype(np.float32)
    return TIMIDModule(config, task="mutex", feature_meta=feature_meta, prompts=prompts).eval()


@pytest.fixture(scope="session")
def default_module() -> TIMIDModule:
    return default_timid(backbone_for(DEFAULT.features).dim)


@pytest.fixture(scope="session")
def default_checkpoint(tmp_path_factory) -> Path:
    """A checkpoint file of TIMID on the default backbone's features."""
    meta = backbone_for(DEFAULT.features).metadata()
    trainer = L.Trainer(accelerator="cpu", logger=False, enable_checkpointing=False,
                        enable_progress_bar=False, enable_model_summary=False)
    trainer.strategy.connect(default_timid(meta["dim"], meta))
    path = tmp_path_factory.mktemp("bench") / "default.ckpt"
    trainer.save_checkpoint(path)
    return path


@pytest.fixture
def one_thread():
    """One torch thread, as `timid monitor` runs by default (--threads 1)."""
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(previous)
