"""A profile's dataset sampled without rendering: what it would hold, checked before anyone renders it.

Every simulated execution a profile plans is drawn through the generic sampler and simulated
(:func:`timid.sim.generate.simulate`: the same plans, schedules and checks as generation) with
no camera: one row an execution (:func:`timid.sim.probe.simulated_table`) with its task,
layout, label, length, the order-free statistics of :mod:`timid.sim.probe`, the idle share,
and the closest two robots came (centre to centre, metres). :func:`sampled_summary` gives the counts and
ranges per task and layout, :func:`timid.sim.probe.probe_auc` the order-free probe per task.
It is how the ``paper`` profile, whose 80-second episodes would take hours to render here, is
checked: ``python -m timid.experiments.scale --profile paper --workers 2`` writes
``book/tables/sampled_<profile>.csv``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd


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
    from timid.sim.probe import probe_auc, simulated_table

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--profile", default="paper")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--out", default=None, help="the table's file (default: book/tables/"
                                                    "sampled_<profile>.csv)")
    args = parser.parse_args(argv)
    table = simulated_table(get_profile(args.profile).dataset, args.seed, workers=args.workers,
                            progress=True)
    out = Path(args.out) if args.out else paths.REPO_ROOT / "book" / "tables" / f"sampled_{args.profile}.csv"
    atomic_write_text(out, table.to_csv(index=False))
    print(sampled_summary(table).to_string(index=False))
    print("order-free probe ROC-AUC:", probe_auc(table))
    print(f"written: {out}")


if __name__ == "__main__":
    main()
