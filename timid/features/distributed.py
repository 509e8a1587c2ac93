"""Running per-video jobs through Lightning's ``Trainer.predict``, sharded over DDP ranks.

One predict step is one job (a video); with ``devices > 1`` Lightning's
distributed sampler gives each rank its own shard (no repeats when predicting),
the ranks run as spawned processes (gloo on CPU), and each writes the records
of its jobs to a JSON file that the caller gathers afterwards. Those files go
to a hidden ``.timid-jobs-<pid>-*`` folder inside the caller's work folder
(beside the outputs, not in the system's temporary folder); one left by a
killed run is removed by the next. One process keeps its records in memory.
The Trainer is only the runner here: its start-up notes are not shown
(:func:`timid.quiet.quiet_lightning`); the progress bar is.
"""

from __future__ import annotations

import os
import re
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import lightning as L
import torch
from lightning.pytorch.strategies import DDPStrategy
from torch.utils.data import DataLoader

from timid.features.allocator import keep_freed_memory
from timid.features.backbones import VideoBackbone
from timid.io import atomic_write_json, read_json, running
from timid.quiet import quiet_lightning

JOBS_PREFIX = ".timid-jobs-"

Job = dict[str, Any]
JobFunction = Callable[[VideoBackbone, Job], dict[str, Any]]


def _first(batch: list[Job]) -> Job:
    return batch[0]


class JobRunner(L.LightningModule):
    """Applies ``function(backbone, job)`` to each job; keeps and saves the returned records.

    The backbone is built by ``make_backbone`` on each rank (in ``setup``), so
    nothing heavy is pickled when ranks are spawned.
    """

    def __init__(self, function: JobFunction, make_backbone: Callable[[], VideoBackbone],
                 records_dir: str | None, threads: int) -> None:
        super().__init__()
        self.function = function
        self.make_backbone = make_backbone
        self.records_dir = records_dir
        self.threads = threads
        self.records: list[dict[str, Any]] = []

    def setup(self, stage: str) -> None:
        torch.set_num_threads(self.threads)
        keep_freed_memory()
        self.backbone = self.make_backbone()
        self.network = self.backbone.model  # registered so that Lightning places it on the device

    def on_predict_start(self) -> None:
        self.backbone.device = self.device

    def predict_step(self, job: Job) -> dict[str, Any]:
        record = self.function(self.backbone, job)
        self.records.append(record)
        return record

    def on_predict_end(self) -> None:
        if self.records_dir is not None:
            atomic_write_json(Path(self.records_dir) / f"rank{self.global_rank}.json", self.records)


def remove_stale_job_folders(workdir: Path) -> list[Path]:
    """Delete the job folders in ``workdir`` of runs whose process is gone."""
    pattern = re.compile(rf"^{re.escape(JOBS_PREFIX)}(\d+)-")
    stale = [folder for folder in workdir.glob(f"{JOBS_PREFIX}*")
             if (match := pattern.match(folder.name)) and not running(int(match[1]))]
    for folder in stale:
        shutil.rmtree(folder, ignore_errors=True)
    return stale


def run_jobs(function: JobFunction, make_backbone: Callable[[], VideoBackbone],
             jobs: list[Job], workdir: str | os.PathLike, *, devices: int = 1,
             accelerator: str = "cpu", progress: bool = True, threads: int = 1) -> list[dict[str, Any]]:
    """Records of ``function`` over all ``jobs``, from every rank (``workdir``: see the module)."""
    trainer_args = dict(accelerator=accelerator, devices=devices, logger=False,
                        enable_checkpointing=False, enable_model_summary=False,
                        enable_progress_bar=progress)
    loader = DataLoader(jobs, batch_size=1, shuffle=False, collate_fn=_first)
    if devices == 1:
        runner = JobRunner(function, make_backbone, None, threads)
        with quiet_lightning():
            L.Trainer(**trainer_args).predict(runner, dataloaders=loader, return_predictions=False)
        return runner.records
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    remove_stale_job_folders(workdir)
    backend = "gloo" if accelerator == "cpu" else None
    strategy = DDPStrategy(start_method="spawn", process_group_backend=backend)
    with tempfile.TemporaryDirectory(prefix=f"{JOBS_PREFIX}{os.getpid()}-", dir=workdir) as records_dir:
        runner = JobRunner(function, make_backbone, records_dir, threads)
        with quiet_lightning():
            L.Trainer(strategy=strategy, **trainer_args).predict(runner, dataloaders=loader,
                                                                 return_predictions=False)
        records: list[dict[str, Any]] = []
        for shard in sorted(Path(records_dir).glob("rank*.json")):
            records += read_json(shard)
    return records
