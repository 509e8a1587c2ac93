"""A profile's dataset sampled without rendering: what it would hold, checked before anyone renders it.

Every simulated execution a profile plans is drawn through the generic sampler and simulated
(:func:`timid.sim.generate.simulate`: the same plans, schedules and checks as generation) with
no camera: one row an execution (:func:`sampled_executions`) with its task, layout, label,
length, the order-free statistics of :mod:`timid.sim.probe`, the idle share, and the closest
two robots came (centre to centre, metres). :func:`sampled_summary` gives the counts and
ranges per task and layout, :func:`timid.sim.probe.probe_auc` the order-free probe per task.
It is how the ``paper`` profile, whose 80-second episodes would take hours to render here, is
checked: ``python -m timid.experiments.scale --profile paper --workers 2`` writes
``book/tables/sampled_<profile>.csv``.
"""

from __future__ import annotations

import argparse
import itertools
import multiprocessing
from pathlib import Path

import numpy as np
import pandas as pd
from tqdm.auto import tqdm

PAIR = 2  # the two jobs of a pair share one simulation (timid.sim.generate.pair_executions)


def closest_robots(positions: np.ndarray) -> float:
    """The smallest centre distance of any two robots over an execution (``(frames, robots,
    >= 2)``), in metres; ``inf`` with one robot."""
    xy = np.asarray(positions, dtype=float)[:, :, :2]
    pairs = list(itertools.combinations(range(xy.shape[1]), 2))
    if not pairs:
        return float("inf")
    return float(min(np.linalg.norm(xy[:, i] - xy[:, j], axis=-1).min() for i, j in pairs))


def execution_row(packed) -> dict:
    """One simulated execution, read as :func:`sampled_executions` describes."""
    from timid.sim.generate import simulate
    from timid.sim.probe import order_free_statistics

    job, config = packed
    _, poses, trace, _ = simulate(job, config)
    positions = np.round(poses, 4)
    return {"episode": job.id, "task": job.task, "layout": job.layout, "label": job.label,
            "group": f"{job.layout}-{job.plan // 2}", "frames": len(trace),
            "closest_robots": closest_robots(positions),
            **order_free_statistics(trace, positions, config.fps)}


def sampled_executions(config, seed: int = 0, workers: int = 1, progress: bool = True) -> pd.DataFrame:
    """One row per simulated (not shifted) execution that ``config`` (a
    :class:`timid.sim.config.DatasetConfig`) plans with ``seed``, in plan order; ``workers``
    processes, each taking the two executions of a pair together."""
    from timid.sim.episodes import plan_jobs

    jobs = [(job, config) for job in plan_jobs(config, seed) if job.domain == "sim"]
    bar = dict(total=len(jobs), unit="execution", desc="sampled", disable=not progress)
    if workers == 1:
        return pd.DataFrame(tqdm(map(execution_row, jobs), **bar))
    with multiprocessing.get_context("spawn").Pool(workers) as pool:
        return pd.DataFrame(tqdm(pool.imap(execution_row, jobs, chunksize=PAIR), **bar))


def sampled_summary(table: pd.DataFrame) -> pd.DataFrame:
    """Per task and layout: the executions of each class, their length in seconds (min, mean,
    max), the idle share (mean, max) and the closest two robots came (metres)."""
    grouped = table.groupby(["task", "layout"], sort=True)
    return grouped.agg(normal=("label", lambda y: int((y == 0).sum())),
                       mistake=("label", lambda y: int((y == 1).sum())),
                       seconds_min=("seconds", "min"), seconds_mean=("seconds", "mean"),
                       seconds_max=("seconds", "max"), idle_mean=("idle_share", "mean"),
                       idle_max=("idle_share", "max"),
                       closest_robots=("closest_robots", "min")).reset_index()


def main(argv=None) -> None:
    from timid import paths
    from timid.io import atomic_write_text
    from timid.profiles import get_profile
    from timid.sim.probe import probe_auc

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--profile", default="paper")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--out", default=None, help="the table's file (default: book/tables/"
                                                    "sampled_<profile>.csv)")
    args = parser.parse_args(argv)
    table = sampled_executions(get_profile(args.profile).dataset, args.seed, args.workers)
    out = Path(args.out) if args.out else paths.REPO_ROOT / "book" / "tables" / f"sampled_{args.profile}.csv"
    atomic_write_text(out, table.to_csv(index=False))
    print(sampled_summary(table).to_string(index=False))
    print("order-free probe ROC-AUC:", probe_auc(table))
    print(f"written: {out}")


if __name__ == "__main__":
    main()
