"""Running per-video jobs through Lightning's ``Trainer.predict``, sharded over DDP ranks.

One predict step is one job (a video); with ``devices > 1`` Lightning's
distributed sampler gives each rank its own shard (no repeats when predicting),
the ranks run as spawned processes (gloo on CPU), and each writes the records
of its jobs to a JSON file that the caller gathers afterwards.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any, Callable

import lightning as L
import torch
from lightning.pytorch.strategies import DDPStrategy
from torch.utils.data import DataLoader

from timid.features.allocator import keep_freed_memory
from timid.features.backbones import VideoBackbone
from timid.io import atomic_write_json, read_json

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
                 records_dir: str, threads: int) -> None:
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
        atomic_write_json(Path(self.records_dir) / f"rank{self.global_rank}.json", self.records)


def run_jobs(function: JobFunction, make_backbone: Callable[[], VideoBackbone],
             jobs: list[Job], *, devices: int = 1, accelerator: str = "cpu", progress: bool = True,
             threads: int = 1) -> list[dict[str, Any]]:
    """Records of ``function`` over all ``jobs``, from every rank."""
    if devices > 1:
        backend = "gloo" if accelerator == "cpu" else None
        strategy = DDPStrategy(start_method="spawn", process_group_backend=backend)
    else:
        strategy = "auto"
    with tempfile.TemporaryDirectory(prefix="timid-jobs-") as records_dir:
        runner = JobRunner(function, make_backbone, records_dir, threads)
        trainer = L.Trainer(accelerator=accelerator, devices=devices, strategy=strategy,
                            logger=False, enable_checkpointing=False,
                            enable_model_summary=False, enable_progress_bar=progress)
        loader = DataLoader(jobs, batch_size=1, shuffle=False, collate_fn=_first)
        trainer.predict(runner, dataloaders=loader, return_predictions=False)
        records: list[dict[str, Any]] = []
        for shard in sorted(Path(records_dir).glob("rank*.json")):
            records += read_json(shard)
    return records
