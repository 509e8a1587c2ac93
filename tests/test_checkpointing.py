"""Checkpoint I/O in the destination folder, random states that round-trip, run folders replaced whole."""

from __future__ import annotations

import random

import numpy as np
import pytest
import torch

from timid.checkpointing import (
    AtomicCheckpointIO,
    ExactResume,
    replacing,
    rng_states,
    set_rng_states,
)
from timid.errors import TimidError


def draws() -> tuple:
    return random.random(), float(np.random.rand()), float(torch.rand(()))


def test_random_states_round_trip_through_a_weights_only_checkpoint(tmp_path):
    random.seed(1), np.random.seed(2), torch.manual_seed(3)
    draws()
    AtomicCheckpointIO().save_checkpoint({"rng": rng_states()}, tmp_path / "last.ckpt")
    expected = [draws() for _ in range(3)]
    random.seed(9), np.random.seed(9), torch.manual_seed(9)
    set_rng_states(AtomicCheckpointIO().load_checkpoint(tmp_path / "last.ckpt")["rng"])
    assert [draws() for _ in range(3)] == expected


def test_checkpoints_are_written_beside_their_destination_and_never_half(tmp_path, monkeypatch):
    seen = []
    real_save = torch.save

    def save_then_die(obj, path):
        seen.append(path)
        real_save(obj, path)
        raise OSError(28, "No space left on device")

    io = AtomicCheckpointIO()
    io.save_checkpoint({"w": torch.ones(2)}, tmp_path / "last.ckpt")
    monkeypatch.setattr(torch, "save", save_then_die)
    with pytest.raises(OSError) as info:
        io.save_checkpoint({"w": torch.zeros(2)}, tmp_path / "last.ckpt")
    assert info.value.filename == str(tmp_path / "last.ckpt")
    assert seen[0].parent == tmp_path and seen[0].name.startswith(".last.ckpt.")
    assert [p.name for p in tmp_path.iterdir()] == ["last.ckpt"]
    assert torch.equal(io.load_checkpoint(tmp_path / "last.ckpt")["w"], torch.ones(2))


def test_unsafe_and_damaged_checkpoints_are_refused_without_advice_to_unpickle(tmp_path):
    import collections
    import pickle

    (tmp_path / "objects.ckpt").write_bytes(pickle.dumps(collections.Counter("ab")))
    with pytest.raises(TimidError) as info:
        AtomicCheckpointIO().load_checkpoint(tmp_path / "objects.ckpt")
    assert str(info.value) == (f"{tmp_path / 'objects.ckpt'}: not a readable checkpoint (it holds "
                               "objects other than tensors and plain data, and is not loaded)")
    (tmp_path / "cut.ckpt").write_bytes(b"PK\x03\x04 half")
    with pytest.raises(TimidError, match="cut.ckpt: not a readable checkpoint"):
        AtomicCheckpointIO().load_checkpoint(tmp_path / "cut.ckpt")


def test_a_replacing_run_touches_the_old_folder_only_when_it_finishes(tmp_path):
    old = tmp_path / "run"
    old.mkdir()
    (old / "metrics.json").write_text("old")
    with pytest.raises(RuntimeError):
        with replacing(old) as new:
            (new / "metrics.json").write_text("half")
            assert (old / "metrics.json").read_text() == "old"
            raise RuntimeError("killed")
    assert (old / "metrics.json").read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]
    with replacing(old) as new:
        (new / "metrics.json").write_text("new")
    assert (old / "metrics.json").read_text() == "new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_a_killed_runs_folder_is_removed_by_the_next(tmp_path):
    import subprocess

    dead = subprocess.Popen(["true"])
    dead.wait()
    (tmp_path / f".run.{dead.pid}.new").mkdir()
    with replacing(tmp_path / "run") as new:
        (new / "x").write_text("1")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


class _Trainer:
    """What :class:`ExactResume` reads of a Trainer, recording the epochs it saves."""

    def __init__(self, max_epochs: int) -> None:
        self.max_epochs, self.saved = max_epochs, []
        self.current_epoch, self.should_stop = 0, False

    def save_checkpoint(self, path, weights_only=False) -> None:
        self.saved.append(self.current_epoch)


@pytest.mark.parametrize("max_epochs, every, stop_after, saved", [
    (12, 5, None, [4, 9, 11]),  # every fifth epoch, and the last one
    (10, 5, None, [4, 9]),  # the last epoch is a fifth one: saved once
    (12, 1, None, list(range(12))),
    (12, 5, 6, [4, 6]),  # stopped early (should_stop): the epoch it stops at
])
def test_last_checkpoint_every_n_epochs_and_at_the_end(max_epochs, every, stop_after, saved):
    trainer, callback = _Trainer(max_epochs), ExactResume("last.ckpt", every_n_epochs=every)
    for epoch in range(max_epochs):
        trainer.current_epoch, trainer.should_stop = epoch, epoch == stop_after
        callback.on_train_epoch_end(trainer, None)
        if trainer.should_stop:
            break
    assert trainer.saved == saved


def test_exact_resume_needs_a_positive_interval():
    with pytest.raises(ValueError, match="every_n_epochs"):
        ExactResume("last.ckpt", every_n_epochs=0)
