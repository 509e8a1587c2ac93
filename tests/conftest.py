"""Shared fixtures: the tiny end-to-end site is built once per test session; a TIMID
checkpoint trained on synthetic features, once per test module that asks for it."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import settings

REPO_ROOT = Path(__file__).resolve().parents[1]
SHARED = REPO_ROOT.parent / "shared"


@pytest.fixture(autouse=True)
def _torch_process_settings():
    """Each test starts from the process's torch settings: a test that changes the thread count
    or the matmul precision cannot change the bits of a later test's training."""
    import torch

    threads, precision = torch.get_num_threads(), torch.get_float32_matmul_precision()
    yield
    torch.set_num_threads(threads)
    torch.set_float32_matmul_precision(precision)


@pytest.fixture(scope="session")
def tiny_site(tmp_path_factory) -> Path:
    """Run `timid reproduce --profile tiny` into a temporary folder; returns that folder."""
    out = tmp_path_factory.mktemp("tiny-site")
    env = {**os.environ, "TIMID_DATA": str(out / "data")}
    timid = Path(sys.executable).with_name("timid")
    result = subprocess.run([str(timid), "reproduce", "--profile", "tiny", "--out", str(out)],
                            capture_output=True, text=True, env=env, timeout=1800)
    assert result.returncode == 0, f"reproduce failed:\n{result.stdout}\n{result.stderr[-4000:]}"
    return out


@pytest.fixture(scope="module")
def checkpoint(request, tmp_path_factory) -> Path:
    """The best checkpoint of TIMID trained one epoch (tiny profile) on a synthetic mutex
    feature tree of feature size ``CHECKPOINT_DIM`` (the test module's, 16 when it has none)."""
    from test_data import make_feature_tree
    from test_engine import TINY

    from timid.engine import Run, train

    root = tmp_path_factory.mktemp("checkpoint")
    make_feature_tree(root, dim=getattr(request.module, "CHECKPOINT_DIM", 16), text_dim=8)
    return train(Run("synth", "mutex", **TINY, settings={"epochs": 1}), out=root / "run",
                 data_root=root, progress=False).best_checkpoint


# Property tests: no per-example deadline (two cores shared by many jobs make timings meaningless).
settings.register_profile("timid", deadline=None, max_examples=200)
settings.load_profile("timid")
