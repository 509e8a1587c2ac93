"""A small hyper-parameter sweep, chosen on validation only (the test split is never read).

Every point of a grid of a model's settings (e.g. ``lr`` and ``dropout``), for
each variant, task and seed, is trained through :func:`timid.engine.train` with
``test=False``. Both kept checkpoints of a run (``best`` on the model's
validation criterion, and ``last``) are scored on the validation videos with
video labels only (:func:`timid.metrics.video_metrics`): ``val_bce``, the BCE of
each video's highest segment probability against its label (lower is better; it
also sees calibration), and ``val_auc``, the video-level ROC-AUC. A finished run
keeps its rows in ``<run>/validation.json`` and is not trained again. The tidy
table (``task, variant, <settings>, seed, select, metric, value``) is saved as
``sweep.csv``; :func:`summary` aggregates seeds (mean, std, n) and ranks the
points by mean ``val_bce``.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import pandas as pd

from timid.errors import TimidError
from timid.experiments.stats import aggregate
from timid.io import atomic_write_json, atomic_write_text, read_json

SELECTIONS = {"best": "best.ckpt", "last": "last.ckpt"}
METRICS = {"val_bce": "video_bce", "val_auc": "video_roc_auc"}
RECORD = "validation.json"


def grid_points(grid: dict[str, Iterable[Any]]) -> list[dict[str, Any]]:
    """Every combination of the grid's values, in the order given."""
    names = list(grid)
    return [dict(zip(names, values)) for values in itertools.product(*(grid[n] for n in names))]


def point_name(variant: str, point: dict[str, Any]) -> str:
    return "_".join([variant, *(f"{k}{v}" for k, v in point.items())])


def validation_rows(run_dir: Path, items: list) -> list[dict[str, Any]]:
    """The validation metrics of a run's best and last checkpoints."""
    from timid.engine import load, score_items
    from timid.metrics import video_metrics

    rows = []
    for select, name in SELECTIONS.items():
        scores, _ = score_items(load(run_dir / "checkpoints" / name), items)
        found = video_metrics(scores)
        rows += [{"select": select, "metric": metric, "value": float(found[key])}
                 for metric, key in METRICS.items()]
    return rows


def sweep(dataset: str, tasks: Iterable[str], grid: dict[str, Iterable[Any]],
          seeds: Iterable[int] = (0, 1, 2), *, out: str | os.PathLike, model: str = "timid",
          variants: Iterable[str] | None = None, profile: str = "default",
          data_root: str | os.PathLike | None = None, progress: bool = True,
          **options: Any) -> pd.DataFrame:
    """Train every (task, variant, point, seed) without testing; the tidy validation table.

    ``options`` go to every training run (``epochs``, ``backbone``, ...). The table is
    written to ``<out>/sweep.csv`` and its :func:`summary` to ``<out>/summary.csv``.
    """
    from tqdm.auto import tqdm

    from timid.data import load_training_data
    from timid.engine import train
    from timid.models import get_spec
    from timid.profiles import get_profile

    out, points = Path(out), grid_points(grid)
    if not points:
        raise TimidError("the sweep grid is empty")
    variants = list(variants or get_spec(model).variants[:1])
    features = get_profile(profile).features
    runs = list(itertools.product(tasks, variants, points, seeds))
    rows, validation = [], {}
    for task, variant, point, seed in tqdm(runs, desc="sweep", unit="run", disable=not progress):
        run_dir = out / task / model / point_name(variant, point) / f"seed{seed}"
        setup = {"dataset": dataset, "model": model, "variant": variant, "task": task,
                 "seed": seed, "point": point, "options": options, "profile": profile}
        record = run_dir / RECORD
        if record.is_file() and read_json(record).get("setup") == setup:
            found = read_json(record)["rows"]
        else:
            train(dataset, task, model=model, variant=variant, profile=profile, out=run_dir,
                  data_root=data_root, seed=seed, progress=False, resume=True, test=False,
                  **(options | point))
            if task not in validation:
                validation[task] = load_training_data(
                    dataset, task, options.get("backbone") or features.backbone,
                    options.get("prompt_encoder") or features.prompt_encoder, data_root).val
            found = validation_rows(run_dir, validation[task])
            atomic_write_json(record, {"setup": setup, "rows": found})
        rows += [{"task": task, "variant": variant, **point, "seed": seed,
                  **{key: row[key] for key in ("select", "metric", "value")}} for row in found]
    table = pd.DataFrame(rows)
    atomic_write_text(out / "sweep.csv", table.to_csv(index=False))
    atomic_write_text(out / "summary.csv", summary(table, list(grid)).to_csv(index=False))
    return table


def summary(table: pd.DataFrame, settings: list[str]) -> pd.DataFrame:
    """Mean, std and seed count of each metric per task, variant, point and selection,
    one row per configuration, ranked within each task by mean ``val_bce``."""
    keys = ("task", "variant", *settings, "select", "metric")
    long = aggregate(table, keys)
    wide = long.pivot_table(index=list(keys[:-1]), columns="metric", values=["mean", "std"],
                            sort=False)
    wide.columns = [f"{metric}_{stat}" for stat, metric in wide.columns]
    wide = wide.reset_index()
    wide["seeds"] = long.groupby(list(keys[:-1]), sort=False)["n"].min().values
    ordered = [c for c in ("val_bce_mean", "val_bce_std", "val_auc_mean", "val_auc_std")
               if c in wide.columns]
    wide = wide[[*keys[:-1], *ordered, "seeds"]]
    return wide.sort_values(["task", "val_bce_mean"]).reset_index(drop=True)


def best_point(summary_table: pd.DataFrame, settings: list[str]) -> pd.DataFrame:
    """Per task, the configuration of lowest mean ``val_bce``."""
    return summary_table.loc[summary_table.groupby("task")["val_bce_mean"].idxmin(),
                             ["task", "variant", *settings, "select", "val_bce_mean",
                              "val_auc_mean"]].reset_index(drop=True)
