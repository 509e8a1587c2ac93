"""The episodes of an arm dataset before anything is simulated: class, mistake kind, seed, split.

Episode ``k`` of the clean class and episode ``k`` of the mistake class are
drawn independently; the split is drawn per class with
:func:`timid.sim.episodes.split_counts`, so every split holds both classes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from timid.sim.arm.config import check_config, class_counts
from timid.sim.config import ArmConfig
from timid.sim.episodes import episode_seed, split_counts

TASK = "grasp"


@dataclass(frozen=True)
class ArmJob:
    id: str
    label: int  # 1: a mistake is planted
    mistake: str | None
    split: str
    index: int
    seed: int


def plan_arm_jobs(config: ArmConfig, seed: int) -> list[ArmJob]:
    """Every episode of the dataset, clean ones first, then those with a mistake."""
    check_config(config)
    jobs = []
    for label, count in enumerate(class_counts(config)):
        train, val, test = split_counts(count, config.test_fraction, config.val_fraction)
        names = ["test"] * test + ["val"] * val + ["train"] * train
        order = np.random.default_rng(episode_seed(seed, label, 7)).permutation(count)
        splits = {int(i): split for i, split in zip(order, names)}
        for k in range(count):
            index = len(jobs)
            jobs.append(ArmJob(
                id=f"{TASK}_e{index:04d}", label=label,
                mistake=config.mistakes[k % len(config.mistakes)] if label else None,
                split=splits[k], index=index, seed=episode_seed(seed, label, k)))
    return jobs
