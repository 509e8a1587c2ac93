"""Exact resume: a run killed with SIGKILL at an epoch and resumed ends as if never interrupted.

Through the `timid train` command on a small synthetic feature tree: the
uninterrupted run and the killed-then-resumed run (same seed) must end with
byte-identical weights in ``last.ckpt`` and ``best.ckpt`` and equal test metrics.
Every run whose weights are compared is its own ``timid`` process started from the
same environment, so no state another test left in this process (torch's thread
count, matmul precision) can make the two differ in the last bits.
A finished run given ``--resume`` does nothing and says so; ``--force``
retrains without touching the old run's files until the new one has finished.
"""

from __future__ import annotations

import hashlib
import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
from test_data import BACKBONE, ENCODER, make_feature_tree

from timid.cli import main

TIMID = str(Path(sys.executable).with_name("timid"))
EPOCHS = 12


def argv(root: Path, out: Path, *extra: str) -> list[str]:
    return ["train", "--dataset", "synth", "--task", "mutex", "--profile", "tiny", "--backbone",
            BACKBONE, "--prompt-encoder", ENCODER, "--epochs", str(EPOCHS), "--seed", "3",
            "--out", str(out), "--data-root", str(root), *extra]


def md5_tree(folder: Path) -> dict[str, str]:
    return {str(p): hashlib.md5(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def weights(path: Path) -> dict[str, bytes]:
    state = torch.load(path, map_location="cpu", weights_only=True)["state_dict"]
    return {key: value.numpy().tobytes() for key, value in state.items()}


def metrics_of(run: Path) -> dict:
    metrics = json.loads((run / "metrics.json").read_text())["test"]
    return {domain: {k: v for k, v in values.items() if k != "inference_seconds"}
            for domain, values in metrics.items()}


def last_epoch(path: Path) -> int:
    return int(torch.load(path, map_location="cpu", weights_only=True)["epoch"])


def timid_process(args: list[str]) -> subprocess.Popen:
    """``timid *args`` in its own process, output discarded."""
    return subprocess.Popen([TIMID, *args], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            env={**os.environ, "PYTHONPATH": str(Path.cwd())})


def run_timid(args: list[str]) -> None:
    assert timid_process(args).wait() == 0, f"timid {' '.join(args)} failed"


def kill_at_epoch(args: list[str], last: Path, epoch: int) -> int:
    """Run ``timid`` in a subprocess and SIGKILL it once ``last`` holds ``epoch``; its epoch."""
    process = timid_process(args)
    try:
        while process.poll() is None:
            if last.is_file() and last_epoch(last) >= epoch:
                process.send_signal(signal.SIGKILL)
                break
            time.sleep(0.02)
    finally:
        process.wait()
    assert process.returncode == -signal.SIGKILL, "the run ended before it could be killed"
    return last_epoch(last)


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    """The feature tree and an uninterrupted run of it."""
    root = tmp_path_factory.mktemp("resume")
    make_feature_tree(root, dim=16, text_dim=8)
    run_timid(argv(root, root / "clean"))
    return root, root / "clean"


def test_a_run_killed_at_an_epoch_and_resumed_equals_the_uninterrupted_one(clean):
    root, reference = clean
    run = root / "killed"
    epoch = random.Random(os.getpid()).randint(2, EPOCHS - 5)
    killed_at = kill_at_epoch(argv(root, run), run / "checkpoints" / "last.ckpt", epoch)
    assert epoch <= killed_at < EPOCHS - 1 and not (run / "metrics.json").exists()
    run_timid(argv(root, run, "--resume"))
    assert last_epoch(run / "checkpoints" / "last.ckpt") == EPOCHS - 1
    for name in ("last.ckpt", "best.ckpt"):
        assert weights(run / "checkpoints" / name) == weights(reference / "checkpoints" / name), name
    assert metrics_of(run) == metrics_of(reference)
    print(f"killed after epoch {killed_at} of 0..{EPOCHS - 1}; weights equal")


def test_resuming_a_finished_run_is_a_no_op_that_says_so(clean, capsys):
    root, reference = clean
    before = md5_tree(reference)
    assert main(argv(root, reference, "--resume")) == 0
    assert "already finished" in capsys.readouterr().out
    assert md5_tree(reference) == before


def test_an_existing_run_needs_resume_or_force(clean, capsys):
    root, reference = clean
    before = md5_tree(reference)
    assert main(argv(root, reference)) == 2
    assert "--resume" in capsys.readouterr().err and md5_tree(reference) == before


def test_force_leaves_the_old_run_untouched_until_the_new_one_finishes(clean, tmp_path):
    root, reference = clean
    run = tmp_path / "run"
    subprocess.run(["cp", "-a", str(reference), str(run)], check=True)
    before = md5_tree(run)
    process = timid_process(argv(root, run, "--force"))
    try:
        while process.poll() is None and not list(tmp_path.glob(".run.*.new/checkpoints/last.ckpt")):
            time.sleep(0.02)
        process.send_signal(signal.SIGKILL)
    finally:
        process.wait()
    assert md5_tree(run) == before, "a killed --force run changed the old run"
    assert main(argv(root, run, "--force", "--seed", "4")) == 0
    assert weights(run / "checkpoints" / "last.ckpt") != weights(reference / "checkpoints" / "last.ckpt")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]
