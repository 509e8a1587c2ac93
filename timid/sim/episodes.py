"""What a dataset holds before anything is simulated: its episodes, their classes, seeds and splits.

Per task there are ``layouts x plans_per_layout_task`` simulated executions
and ``shifted_per_task`` shifted ones (layout 0). Executions come in pairs
(plans ``2k`` and ``2k + 1``): both share one seed, hence one plan content,
and the first is normal, the second a mistake (see :mod:`timid.sim.plans`).
The split is drawn per (task, class) so that every split holds both classes:
``test_fraction`` of the executions go to test, ``val_fraction`` of the rest
to val, the others to train; shifted executions are all test.
:func:`check_config` rejects a bad configuration before anything is written.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from timid.errors import TimidError
from timid.sim.config import DatasetConfig
from timid.sim.layouts import LAYOUTS, MAX_ROBOTS, get_layouts
from timid.sim.objects import OBJECTS
from timid.sim.propositions import derived_names
from timid.sim.record import CAMERAS, SHIFTED_VIEWS
from timid.specs import check_propositions, get_task


@dataclass(frozen=True)
class EpisodeJob:
    id: str
    task: str
    layout: int
    domain: str
    label: int
    split: str
    plan: int
    seed: int  # shared by the two executions of a pair


def episode_seed(seed: int, *keys: int) -> int:
    """An independent 32-bit seed per key tuple, stable across runs and processes."""
    return int(np.random.SeedSequence([seed, *keys]).generate_state(1)[0])


def plan_counts(config: DatasetConfig) -> tuple[int, ...]:
    """Executions per (layout, task), one count per task."""
    counts = config.plans_per_layout_task
    return tuple(counts) if isinstance(counts, (tuple, list)) else (counts,) * len(config.tasks)


def _fail(field: str, problem: str) -> None:
    raise TimidError(f"dataset.{field}: {problem}")


def check_config(config: DatasetConfig) -> None:
    """Raise a one-line :class:`TimidError` naming the first bad field of ``config``."""
    if not config.tasks:
        _fail("tasks", "no task given")
    for name in config.tasks:
        check_propositions(get_task(name), OBJECTS, derived_names(OBJECTS, config.robots))
    if not 1 <= config.layouts <= len(LAYOUTS):
        _fail("layouts", f"must be between 1 and {len(LAYOUTS)}, got {config.layouts}")
    counts = config.plans_per_layout_task
    if isinstance(counts, (tuple, list)) and len(counts) != len(config.tasks):
        _fail("plans_per_layout_task", f"gives {len(counts)} counts for {len(config.tasks)} tasks")
    if any(not isinstance(n, int) or n < 1 for n in plan_counts(config)):
        _fail("plans_per_layout_task", f"must be whole numbers >= 1, got {counts!r}")
    if not 2 <= config.robots <= MAX_ROBOTS:
        _fail("robots", f"must be between 2 (a mutex mistake needs two robots at once) and {MAX_ROBOTS} "
              f"(depot slots and colours), got {config.robots}")
    sim_views = tuple(v for v in CAMERAS if v not in SHIFTED_VIEWS)
    if not config.views:
        _fail("views", f"no view given (choose from {', '.join(sim_views)})")
    for view in config.views:
        if view not in sim_views:
            _fail("views", f"unknown view {view!r} (choose from {', '.join(sim_views)})")
    if len(set(config.views)) != len(config.views):
        _fail("views", f"repeats a view: {list(config.views)}")
    for name in ("image_size", "fps"):
        value = getattr(config, name)
        if not isinstance(value, int) or value < 1:
            _fail(name, f"must be a whole number >= 1, got {value!r}")
    if config.image_size < 16:
        _fail("image_size", f"must be at least 16 pixels, got {config.image_size}")
    if not config.episode_seconds > 0:
        _fail("episode_seconds", f"must be > 0, got {config.episode_seconds!r}")
    if not 0 <= config.length_jitter < 1:
        _fail("length_jitter", f"must be in [0, 1), got {config.length_jitter!r}")
    if not isinstance(config.shifted_per_task, int) or config.shifted_per_task < 0:
        _fail("shifted_per_task", f"must be a whole number >= 0, got {config.shifted_per_task!r}")
    check_splits_and_workers(config, "dataset")


def check_splits_and_workers(config, section: str) -> None:
    """The checks of every domain's config: ``test_fraction`` and ``val_fraction`` in (0, 1),
    ``workers`` None or a whole number >= 1; the :class:`TimidError` names ``section.field``."""
    for name in ("test_fraction", "val_fraction"):
        value = getattr(config, name)
        if not 0 < value < 1:
            raise TimidError(f"{section}.{name}: must be in (0, 1), got {value!r}")
    workers = config.workers
    if workers is not None and (not isinstance(workers, int) or isinstance(workers, bool) or workers < 1):
        raise TimidError(f"{section}.workers: must be a whole number >= 1, got {workers!r}")


def split_counts(n: int, test_fraction: float, val_fraction: float) -> tuple[int, int, int]:
    """(train, val, test) counts for ``n`` executions of one class; each at least 1."""
    if n < 3:
        raise TimidError(f"dataset.plans_per_layout_task: need at least 3 executions per class and task to "
                         f"fill train, val and test; got {n} (raise plans_per_layout_task or layouts)")
    test = max(1, round(test_fraction * n))
    val = max(1, round(val_fraction * (n - test)))
    if n - test - val < 1:
        raise TimidError(f"dataset.test_fraction: leaves no training execution of {n} per class "
                         f"(test {test}, val {val})")
    return n - test - val, val, test


def plan_jobs(config: DatasetConfig, seed: int) -> list[EpisodeJob]:
    """Every episode of the dataset, with its class and split decided up front."""
    check_config(config)
    layouts = get_layouts(config.layouts)
    jobs = []
    for t, (name, count) in enumerate(zip(config.tasks, plan_counts(config))):
        task = get_task(name)
        sim = [(layout, plan, plan % 2) for layout in range(len(layouts)) for plan in range(count)]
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
                seed=episode_seed(seed, t, layout, plan // 2, 0)))
        for plan in range(config.shifted_per_task):
            jobs.append(EpisodeJob(
                id=f"{task.name}_shifted_p{plan:02d}", task=task.name, layout=0, domain="shifted",
                label=plan % 2, split="test", plan=plan, seed=episode_seed(seed, t, 0, plan // 2, 1)))
    return jobs
