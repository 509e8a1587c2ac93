"""Runs that learn the same thing: which task key trains as another does, and taking its weights.

A leave-one-task-out run on a dataset of two tasks learns the other task alone, as that
task's own run does (:func:`training_twin`); the grid then tests it with the twin's weights
(:func:`take_weights`) instead of training them again (``timid.engine.train(trained_as=...)``).
"""

from __future__ import annotations

import os
from pathlib import Path

import torch

from timid import tasksets
from timid.data import dataset_tasks
from timid.errors import TimidError
from timid.models.base import MistakeModel


def take_weights(module: MistakeModel, other: MistakeModel, checkpoint: Path) -> None:
    """Load into ``module`` the weights of ``other`` (loaded from ``checkpoint``), a run that
    learnt what ``module`` would: the same model and network, and the same standardisation
    statistics (so the same training videos); the prompts of the tasks ``module`` is tested
    on are its own."""
    mine, theirs = module.state_dict(), other.state_dict()
    prompts = {"task_prompts", "prompts"}
    differ = sorted(k for k in set(mine) | set(theirs) if k not in prompts and (
        k not in mine or k not in theirs or mine[k].shape != theirs[k].shape))
    if getattr(module, "config", None) != getattr(other, "config", None) or differ:
        raise TimidError(f"{checkpoint}: another network ({differ[0] if differ else 'its config'} "
                         "differs); it did not learn what this run would")
    stats = [k for k in mine if k.startswith("feature_")]
    if any(not torch.equal(mine[k], theirs[k]) for k in stats):
        raise TimidError(f"{checkpoint}: standardised with other statistics, so trained on other "
                         "videos; it did not learn what this run would")
    module.load_state_dict({k: v for k, v in theirs.items() if k not in prompts} |
                           {k: v for k, v in mine.items() if k in prompts})


def training_twin(dataset: str, task: str, data_root: str | os.PathLike | None = None) -> str | None:
    """The one-task key that trains as the task key ``task`` does, or ``None``: a
    leave-one-task-out run whose other tasks are one learns that task alone, with its videos
    and prompts (``all-but-mutex`` on a dataset of mutex and ordering: ``ordering``), the same
    weights up to float rounding (its prompt pair is gathered per video, not shared)."""
    if tasksets.held_out_task(task) is None:
        return None
    selection = tasksets.resolve(task, None, lambda: dataset_tasks(dataset, data_root))
    return selection.train[0] if len(selection.train) == 1 else None
