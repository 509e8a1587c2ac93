"""How many restarts a run needs: every restart trained, the engine's rule replayed for each bar.

A run of TIMID's default recipe trains ``restarts`` seeds and more, up to ``max_restarts``,
while none is sufficient for the share ``sufficient`` of the validation mistake videos
(:func:`timid.engine.enough_restarts`), and keeps one (:func:`timid.engine.kept_restart`).
Here each (task, seed) trains all ``max_restarts`` of them (the same seeds a run uses); each
restart's validation reading (what the rule sees) is kept beside its validation and test
segment F1 (:func:`restart_rows`), and :func:`replay` gives, for each bar, what the runs
would have kept: the bar is chosen on the validation F1, the test F1 is reported.
``python -m timid.experiments.restarts --profile default --jobs 2`` writes
``book/tables/restarts_<profile>.csv`` and prints the replay; ``--backbone trace`` trains the
same runs on another backbone's features (perfect perception) into
``restarts_<profile>_<backbone>.csv`` (:func:`table_path`), so that a bar is chosen on both.
"""

from __future__ import annotations

import argparse
import os
from dataclasses import replace
from pathlib import Path

import pandas as pd

from timid.io import read_json

BARS = (0.5, 0.6, 0.7, 0.8, 0.9, 1.0)
READING = ("val_sufficiency", "val_flagged", "val_video_auc")


def restart_rows(run_dir: str | os.PathLike, dataset: str, task: str, seed: int,
                 data_root: str | os.PathLike | None = None) -> list[dict]:
    """One row per restart of the run in ``run_dir`` (its ``restarts.json``): the rule's
    reading, and the validation and simulated-test segment F1 of its checkpoint."""
    from timid.data import load_training_data
    from timid.engine import RESTARTS, domain_test_sets, load, score_items
    from timid.metrics import evaluate_scores

    run_dir = Path(run_dir)
    rows, splits = [], None
    for reading in read_json(run_dir / RESTARTS)["restarts"]:
        module = load(run_dir / reading["checkpoint"])
        if splits is None:  # the restarts of a run read the same features: one load serves all
            meta = module.feature_meta
            data = load_training_data(dataset, task, meta.get("backbone"), meta.get("prompt_encoder"),
                                      data_root, seed)
            tests = domain_test_sets(module, dataset, "sim", data_root)
            splits = data.val, next(iter(tests.values()))
        val, _ = score_items(module, splits[0])
        test, _ = score_items(module, splits[1])
        rows.append({"task": task, "seed": seed, "restart": reading["restart"],
                     "restart_seed": reading["seed"], **{k: reading[k] for k in READING},
                     "val_F1": evaluate_scores(val)["F1"], "test_F1": evaluate_scores(test)["F1"],
                     "train_seconds": reading["train_seconds"]})
    return rows


def table_path(profile: str, backbone: str | None = None) -> Path:
    """The committed table of a profile's restarts study, on its own backbone or ``backbone``."""
    from timid import paths

    name = f"restarts_{profile}" + (f"_{backbone}" if backbone else "")
    return paths.REPO_ROOT / "book" / "tables" / f"{name}.csv"


def replay(table: pd.DataFrame, recipe, bars=BARS, keep=None) -> pd.DataFrame:
    """Per bar and task: the kept restarts' validation and test F1 (%, mean and std over seeds)
    and the trainings the rule takes, had ``recipe`` that ``sufficient`` bar; ``keep(readings,
    bar)`` is the restart kept of those trained (default the engine's
    :func:`~timid.engine.kept_restart`; :func:`~timid.engine.most_sufficient` to compare)."""
    from timid.engine import enough_restarts, kept_restart

    keep = keep or kept_restart
    rows = []
    for bar in bars:
        rule = replace(recipe, sufficient=bar)
        for task, runs in table.groupby("task", sort=True):
            kept, trainings = [], 0
            for _, run in runs.groupby("seed"):
                readings = []
                for reading in run.sort_values("restart").to_dict("records"):
                    if enough_restarts(readings, rule):
                        break
                    readings.append(reading)
                kept.append(keep(readings, bar))
                trainings += len(readings)
            picked = pd.DataFrame(kept)
            rows.append({"sufficient": bar, "task": task,
                         "val F1 mean": 100 * picked["val_F1"].mean(),
                         "val F1 std": 100 * picked["val_F1"].std(),
                         "test F1 mean": 100 * picked["test_F1"].mean(),
                         "test F1 std": 100 * picked["test_F1"].std(),
                         "test F1 per seed": " ".join(f"{100 * v:.1f}" for v in picked["test_F1"]),
                         "trainings": trainings})
    return pd.DataFrame(rows)


def main(argv=None) -> None:
    from timid import paths
    from timid.experiments.chapters import seeds
    from timid.experiments.grid import Cell, run_records
    from timid.io import atomic_write_text
    from timid.profiles import get_profile

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--profile", default="default")
    parser.add_argument("--runs", default=None, help="the runs' folder (default: outputs/<profile>/restarts)")
    parser.add_argument("--data-root", default=None)
    parser.add_argument("--jobs", type=int, default=None)
    parser.add_argument("--backbone", default=None,
                        help="train on this backbone's features (default: the profile's)")
    args = parser.parse_args(argv)
    profile = get_profile(args.profile)
    most = profile.train.most_restarts
    runs = Path(args.runs or paths.REPO_ROOT / "outputs" / args.profile / "restarts")
    options = {"restarts": most, "max_restarts": most}
    if args.backbone:
        runs, options["backbone"] = runs / args.backbone, args.backbone
    cells = [Cell(args.profile, "timid", "full", task, seed)
             for task in profile.dataset.tasks for seed in seeds(args.profile)]
    run_records(cells, runs, args.profile, args.data_root, options, jobs=args.jobs)
    table = pd.DataFrame([row for cell in cells for row in restart_rows(
        cell.run_dir(runs), cell.dataset, cell.task, cell.seed, args.data_root)])
    out = table_path(args.profile, args.backbone)
    atomic_write_text(out, table.to_csv(index=False))
    print(replay(table, profile.train).to_string(index=False))
    print(f"written: {out}")


if __name__ == "__main__":
    main()
