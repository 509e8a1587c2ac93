"""Lightning's noise stays out of timid's output (the CLI's and the notebooks'): its tips are
dropped, its pytree deprecation too, and feature extraction's Trainer shows no start-up notes."""

from __future__ import annotations

import logging
import warnings

import lightning as L
import pytest
import torch

from timid.features.distributed import run_jobs
from timid.quiet import NOTES_LOGGER, TIP, drop_lightning_noise


class FakeBackbone:
    """What the job runner needs of a backbone: a network to place and a device."""

    def __init__(self):
        self.model, self.device = torch.nn.Linear(1, 1), "cpu"


class Recorder(logging.Handler):
    def __init__(self):
        super().__init__()
        self.messages = []

    def emit(self, record):
        self.messages.append(record.getMessage())


@pytest.fixture
def notes():
    """The messages Lightning logs to its notes logger during the test."""
    handler, logger = Recorder(), logging.getLogger(NOTES_LOGGER)
    logger.addHandler(handler)
    yield handler.messages
    logger.removeHandler(handler)


def bare_trainer():
    return L.Trainer(logger=False, enable_checkpointing=False, enable_progress_bar=False)


def two_jobs(workdir):
    return run_jobs(lambda backbone, job: {"video": job["video"]}, FakeBackbone,
                    [{"video": "a"}, {"video": "b"}], workdir, progress=False)


def test_tips_are_dropped_while_a_bare_trainer_still_logs_its_notes(notes, monkeypatch):
    bare_trainer()
    assert any(m.startswith("GPU available") for m in notes)
    assert not any(m.startswith(TIP) for m in notes)
    monkeypatch.setattr(logging.getLogger(NOTES_LOGGER), "filters", [])  # without the filter
    bare_trainer()
    assert any(m.startswith(TIP) for m in notes)


def test_feature_extraction_shows_no_notes_and_no_pytree_deprecation(notes, tmp_path):
    def leafspec(caught):
        return [w for w in caught if "LeafSpec" in str(w.message)]

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")  # over timid's filter: Lightning's predict loop raises it
        records = two_jobs(tmp_path)
    assert leafspec(caught) and records == [{"video": "a"}, {"video": "b"}]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        drop_lightning_noise()  # what importing timid.quiet installed, put back over "always"
        assert two_jobs(tmp_path) == records
    assert not leafspec(caught)
    assert notes == []


def test_importing_the_simulation_prints_no_pybullet_banner():
    """pybullet's C code prints its build time when imported; through timid.sim it does not."""
    import subprocess
    import sys

    result = subprocess.run([sys.executable, "-c", "import timid.sim.generate, timid.sim.record"],
                            capture_output=True, text=True, check=True)
    assert (result.stdout, result.stderr) == ("", "")
    bare = subprocess.run([sys.executable, "-c", "import pybullet"], capture_output=True, text=True)
    assert "pybullet build time" in bare.stdout + bare.stderr  # what the test guards against
