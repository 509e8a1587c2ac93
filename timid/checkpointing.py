"""Checkpoints that resume exactly and are whole or absent, and run folders replaced whole.

* :class:`AtomicCheckpointIO` is Lightning's checkpoint I/O writing through
  :func:`timid.io.atomic_path` (a temporary file in the destination folder,
  fsynced, renamed) and reading weights-only: a checkpoint is never half there
  and loading one never runs code from it.
* :class:`ExactResume` writes ``last.ckpt`` at the end of every fifth training
  epoch and of the last one (after validation; a checkpoint of TIMID with its
  optimiser state is ~60 MB, and writing one every epoch cost ~10 % of a default
  training) and puts the random states in it: Python's, NumPy's and
  torch's (CPU and CUDA), which drive dropout, the training crop and the
  sampler's shuffle (its seed is drawn from torch's generator as each epoch
  starts). Lightning's checkpoint holds the rest: weights, optimiser, scheduler,
  loop counters and callbacks. Restored on resume, a killed run continues on
  the same path as one never interrupted. Under DDP every rank restores the
  states rank 0 saved.
* :func:`replacing` gives a fresh folder beside a run folder, which replaces
  the old one only once the new run has finished (``--force``).
"""

from __future__ import annotations

import os
import pickle
import random
import re
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import torch
from lightning.pytorch.callbacks import Callback
from lightning.pytorch.plugins.io import TorchCheckpointIO

from timid.errors import TimidError
from timid.io import atomic_path, running

RNG_KEY = "timid_rng_states"


class AtomicCheckpointIO(TorchCheckpointIO):
    """Save through a temporary file in the destination folder; load weights-only."""

    def save_checkpoint(self, checkpoint: dict[str, Any], path, storage_options=None) -> None:
        with atomic_path(path) as tmp:
            torch.save(checkpoint, tmp)

    def load_checkpoint(self, path, map_location=None, weights_only=None) -> dict[str, Any]:
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"{path}: checkpoint not found")
        try:
            return torch.load(path, map_location=map_location or "cpu", weights_only=True)
        except Exception as err:  # truncated, foreign or unsafe: torch raises many kinds
            raise TimidError(f"{path}: not a readable checkpoint ({describe_load_error(err)})") \
                from None


def describe_load_error(err: Exception) -> str:
    """Why ``torch.load(weights_only=True)`` refused a file, without torch's advice to unpickle."""
    if isinstance(err, pickle.UnpicklingError) and "Weights only" in str(err):
        return "it holds objects other than tensors and plain data, and is not loaded"
    first = str(err).splitlines()[0] if str(err) else ""
    return f"{type(err).__name__}: {first}" if first else type(err).__name__


def rng_states() -> dict[str, Any]:
    """Every random state training draws from, in types a weights-only load accepts."""
    kind, keys, position, has_gauss, gauss = np.random.get_state()
    states = {"python": random.getstate(),
              "numpy": [kind, torch.from_numpy(keys.astype(np.int64)), position, has_gauss, gauss],
              "torch": torch.get_rng_state()}
    if torch.cuda.is_available():
        states["cuda"] = torch.cuda.get_rng_state_all()
    return states


def set_rng_states(states: dict[str, Any]) -> None:
    version, internal, gauss_next = states["python"]
    random.setstate((version, tuple(internal), gauss_next))
    kind, keys, position, has_gauss, gauss = states["numpy"]
    np.random.set_state((kind, keys.numpy().astype(np.uint32), position, has_gauss, gauss))
    torch.set_rng_state(states["torch"])
    if "cuda" in states and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(states["cuda"])


class ExactResume(Callback):
    """``last.ckpt`` every ``every_n_epochs`` training epochs and after the last one,
    carrying the random states (see the module); a killed run loses at most
    ``every_n_epochs - 1`` epochs."""

    def __init__(self, path: str | os.PathLike, every_n_epochs: int = 5) -> None:
        if every_n_epochs < 1:
            raise ValueError(f"every_n_epochs must be at least 1, not {every_n_epochs}")
        self.path, self.every_n_epochs = Path(path), every_n_epochs

    def on_train_epoch_end(self, trainer, pl_module) -> None:
        epoch = trainer.current_epoch + 1  # epochs done
        if epoch % self.every_n_epochs == 0 or epoch >= trainer.max_epochs or trainer.should_stop:
            trainer.save_checkpoint(self.path, weights_only=False)  # said: Lightning logs otherwise

    def on_save_checkpoint(self, trainer, pl_module, checkpoint: dict[str, Any]) -> None:
        checkpoint[RNG_KEY] = rng_states()

    def on_load_checkpoint(self, trainer, pl_module, checkpoint: dict[str, Any]) -> None:
        if RNG_KEY not in checkpoint:
            raise TimidError(f"{self.path}: a checkpoint without random states (written by an "
                             "older timid); it cannot resume exactly, pass --force to retrain")
        set_rng_states(checkpoint[RNG_KEY])


@contextmanager
def replacing(out_dir: str | os.PathLike) -> Iterator[Path]:
    """A fresh folder beside ``out_dir``; it becomes ``out_dir`` only if the block succeeds.

    Until then the old run's files stay as they were; the new folder of a run
    that was killed is removed by the next one.
    """
    out_dir = Path(out_dir)
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    pattern = re.compile(rf"^\.{re.escape(out_dir.name)}\.(\d+)\.(new|old)$")
    for stale in out_dir.parent.iterdir():
        match = pattern.match(stale.name)
        if match and not running(int(match[1])):
            shutil.rmtree(stale, ignore_errors=True)
    staging = out_dir.with_name(f".{out_dir.name}.{os.getpid()}.new")
    old = out_dir.with_name(f".{out_dir.name}.{os.getpid()}.old")
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir()
    try:
        yield staging
        if out_dir.exists():
            os.replace(out_dir, old)
        os.replace(staging, out_dir)
        shutil.rmtree(old, ignore_errors=True)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
