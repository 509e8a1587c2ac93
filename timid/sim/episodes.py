"""What a dataset holds before anything is simulated: its episodes, their classes, seeds and splits.

Per task there are ``layouts x plans_per_layout_task`` simulated executions,
half aiming at normal and half at mistake, and ``shifted_per_task`` shifted
ones (layout 0, half and half). The split is drawn per (task, class) so that
every split holds both classes: ``test_fraction`` of the executions go to
test, ``val_fraction`` of the rest to val, the others to train; shifted
executions are all test.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from timid.errors import TimidError
from timid.profiles import DatasetConfig
from timid.sim.layouts import get_layouts
from timid.specs import get_task


@dataclass(frozen=True)
class EpisodeJob:
    id: str
    task: str
    layout: int
    domain: str
    label: int
    split: str
    plan: int
    seed: int


def episode_seed(seed: int, *keys: int) -> int:
    """An independent 32-bit seed per episode, stable across runs and processes."""
    return int(np.random.SeedSequence([seed, *keys]).generate_state(1)[0])


def split_counts(n: int, test_fraction: float, val_fraction: float) -> tuple[int, int, int]:
    """(train, val, test) counts for ``n`` executions of one class; each at least 1."""
    if n < 3:
        raise TimidError(f"need at least 3 executions per class and task to fill train, val and "
                         f"test; got {n} (raise plans_per_layout_task or layouts)")
    test = max(1, round(test_fraction * n))
    val = max(1, round(val_fraction * (n - test)))
    return n - test - val, val, test


def plan_jobs(config: DatasetConfig, seed: int) -> list[EpisodeJob]:
    """Every episode of the dataset, with its class and split decided up front."""
    if config.robots < 1:
        raise TimidError(f"robots must be at least 1, got {config.robots}")
    if config.robots < 2:
        raise TimidError("robots must be at least 2: a mutex mistake needs two robots at once")
    layouts = get_layouts(config.layouts)
    if config.plans_per_layout_task < 1 or config.shifted_per_task < 0:
        raise TimidError("plans_per_layout_task must be >= 1 and shifted_per_task >= 0")
    jobs = []
    for t, name in enumerate(config.tasks):
        task = get_task(name)
        sim = [(layout, plan, plan % 2) for layout in range(len(layouts))
               for plan in range(config.plans_per_layout_task)]
        splits = {}
        for label in (0, 1):
            members = [item for item in sim if item[2] == label]
            train, val, test = split_counts(len(members), config.test_fraction, config.val_fraction)
            order = np.random.default_rng(episode_seed(seed, t, label, 7)).permutation(len(members))
            names = ["test"] * test + ["val"] * val + ["train"] * train
            splits.update({members[i]: split for i, split in zip(order, names)})
        for layout, plan, label in sim:
            jobs.append(EpisodeJob(
                id=f"{task.name}_{layouts[layout].name}_p{plan:02d}", task=task.name, layout=layout,
                domain="sim", label=label, split=splits[(layout, plan, label)], plan=plan,
                seed=episode_seed(seed, t, layout, plan, 0)))
        for plan in range(config.shifted_per_task):
            jobs.append(EpisodeJob(
                id=f"{task.name}_shifted_p{plan:02d}", task=task.name, layout=0, domain="shifted",
                label=plan % 2, split="test", plan=plan, seed=episode_seed(seed, t, 0, plan, 1)))
    return jobs
