"""A small hyper-parameter sweep, chosen on validation only (the test split is never read).

Every point of a grid of a model's settings (e.g. ``lr`` and ``dropout``), for each variant,
task and seed, is trained through :func:`timid.engine.train` with ``test=False``, ``jobs``
runs at once in their own processes. Both kept checkpoints of a run (``best``, the one its
``select`` rule keeps on validation, and ``last``) are scored on the validation videos:

* with video labels only (:func:`timid.metrics.video_metrics`): ``val_bce``, the BCE of each
  video's highest segment probability against its label (lower is better; it also sees
  calibration), and ``val_auc``, the video-level ROC-AUC;
* ``val_sufficiency``, also from video labels: the share of mistake videos whose flagged
  segments alone still read as a mistake
  (:func:`timid.evidence.evidence_sufficiency`; it tells a run that flags the
  mistake from one that flags the segments after it);
* ``val_f1``, the paper's segment F1 with the validation split's frame labels: what chooses a
  point (:func:`summary` ranks by its mean), because the video metrics cannot tell a run that
  finds the mistake from one that flags whole mistake videos (chapter 09). The models still
  learn from video labels only; the frame labels of the validation videos choose among a few
  settings, as a user with a handful of annotated videos would.

A finished run keeps its rows in ``<run>/validation.json`` and is not trained again (a record
of older code, with fewer metrics, is scored again). The tidy table (``task, variant,
<settings>, seed, checkpoint, metric, value``; ``checkpoint`` is ``best`` or ``last``, apart
from a ``select`` setting the grid may vary) is saved as ``sweep.csv``; :func:`summary`
aggregates seeds (mean, std, n).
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

CHECKPOINTS = {"best": "best.ckpt", "last": "last.ckpt"}
METRICS = {"val_bce": "video_bce", "val_auc": "video_roc_auc"}
SUFFICIENCY = "val_sufficiency"
F1 = "val_f1"
RANK_BY = F1  # what chooses a point: the highest mean over seeds
RECORD = "validation.json"


def grid_points(grid: dict[str, Iterable[Any]]) -> list[dict[str, Any]]:
    """Every combination of the grid's values, in the order given."""
    names = list(grid)
    return [dict(zip(names, values)) for values in itertools.product(*(grid[n] for n in names))]


def point_name(variant: str, point: dict[str, Any]) -> str:
    return "_".join([variant, *(f"{k}{v}" for k, v in point.items())])


def validation_rows(run_dir: Path, items: list) -> list[dict[str, Any]]:
    """The validation metrics of a run's best and last checkpoints."""
    from timid.data import LoadedVideo
    from timid.engine import load, score_items
    from timid.evidence import evidence_sufficiency
    from timid.metrics import evaluate_scores, video_metrics

    items = [LoadedVideo.of(item) for item in items]
    rows = []
    for checkpoint, name in CHECKPOINTS.items():
        module = load(run_dir / "checkpoints" / name)
        scores, _ = score_items(module, items)
        found = {metric: video_metrics(scores)[key] for metric, key in METRICS.items()}
        found[SUFFICIENCY] = evidence_sufficiency(module, items, [s.probabilities for s in scores])
        found[F1] = evaluate_scores(scores)["F1"]
        rows += [{"checkpoint": checkpoint, "metric": metric, "value": float(value)}
                 for metric, value in found.items()]
    return rows


def recorded_rows(run_dir: Path, setup: dict[str, Any]) -> list[dict[str, Any]] | None:
    """The rows a finished run of ``setup`` stored, or ``None`` (none stored, or another setup)."""
    record = run_dir / RECORD
    if not record.is_file() or read_json(record).get("setup") != setup:
        return None
    return read_json(record)["rows"]


def complete(rows: list[dict[str, Any]]) -> bool:
    """Whether stored rows hold every metric, each of a named checkpoint (a record of older
    code may not)."""
    return ({*METRICS, SUFFICIENCY, F1} <= {row["metric"] for row in rows}
            and all("checkpoint" in row for row in rows))


def train_run(run_dir: Path, setup: dict[str, Any], data_root, options: dict[str, Any]) -> None:
    """Train one run of the sweep (validation only, resumable)."""
    from timid.engine import Run, train

    run = Run.from_options(setup["dataset"], setup["task"], options | setup["point"],
                           model=setup["model"], variant=setup["variant"], seed=setup["seed"],
                           profile=setup["profile"])
    train(run, out=run_dir, data_root=data_root, existing="resume", progress=False, test=False)


def sweep(dataset: str, tasks: Iterable[str], grid: dict[str, Iterable[Any]],
          seeds: Iterable[int] = (0, 1, 2), *, out: str | os.PathLike, model: str = "timid",
          variants: Iterable[str] | None = None, profile: str = "default",
          data_root: str | os.PathLike | None = None, progress: bool = True,
          jobs: int = 1, **options: Any) -> pd.DataFrame:
    """Train every (task, variant, point, seed) without testing; the tidy validation table.

    ``options`` go to every training run (``epochs``, ``backbone``, ...); ``jobs`` runs train
    at once (:func:`timid.experiments.grid.cell_executor`). The table is written to
    ``<out>/sweep.csv`` and its :func:`summary` to ``<out>/summary.csv``.
    """
    from tqdm.auto import tqdm

    from timid.data import load_training_data
    from timid.experiments.grid import cell_executor
    from timid.models import get_spec
    from timid.profiles import get_profile

    out, points = Path(out), grid_points(grid)
    if not points:
        raise TimidError("the sweep grid is empty")
    variants = list(variants or get_spec(model).variants[:1])
    features = get_profile(profile).features
    runs = []
    for task, variant, point, seed in itertools.product(tasks, variants, points, seeds):
        setup = {"dataset": dataset, "model": model, "variant": variant, "task": task,
                 "seed": seed, "point": point, "options": options, "profile": profile}
        runs.append((out / task / model / point_name(variant, point) / f"seed{seed}", setup))
    stored = {index: rows for index, (run_dir, setup) in enumerate(runs)
              if (rows := recorded_rows(run_dir, setup)) is not None}
    found = {index: rows for index, rows in stored.items() if complete(rows)}
    todo = [index for index in range(len(runs)) if index not in stored]
    validation = {}

    def record(index: int) -> None:
        run_dir, setup = runs[index]
        task = setup["task"]
        if task not in validation:
            validation[task] = load_training_data(
                dataset, task, options.get("backbone") or features.backbone,
                options.get("prompt_encoder") or features.prompt_encoder, data_root).val
        found[index] = validation_rows(run_dir, validation[task])
        atomic_write_json(run_dir / RECORD, {"setup": setup, "rows": found[index]})

    with tqdm(total=len(runs), initial=len(found), desc="sweep", unit="run",
              disable=not progress) as bar, cell_executor(jobs) as executor:
        for index in [index for index in stored if index not in found]:  # trained, scored again
            record(index)
            bar.update()
        calls = [(*runs[index], data_root, options) for index in todo]
        for position, _ in executor.run(train_run, calls):
            record(todo[position])
            bar.update()
    rows = []
    for index, (_, setup) in enumerate(runs):
        rows += [{"task": setup["task"], "variant": setup["variant"], **setup["point"],
                  "seed": setup["seed"], **{key: row[key] for key in ("checkpoint", "metric", "value")}}
                 for row in found[index]]
    table = pd.DataFrame(rows)
    atomic_write_text(out / "sweep.csv", table.to_csv(index=False))
    atomic_write_text(out / "summary.csv", summary(table, list(grid)).to_csv(index=False))
    return table


def summary(table: pd.DataFrame, settings: list[str]) -> pd.DataFrame:
    """Mean, std and seed count of each metric per task, variant, point and checkpoint,
    one row per configuration, ranked within each task by mean :data:`RANK_BY` (highest
    first; a table of older code without it: by mean ``val_bce``, lowest first)."""
    keys = ("task", "variant", *settings, "checkpoint", "metric")
    long = aggregate(table, keys)
    wide = long.pivot_table(index=list(keys[:-1]), columns="metric", values=["mean", "std"],
                            sort=False)
    wide.columns = [f"{metric}_{stat}" for stat, metric in wide.columns]
    wide = wide.reset_index()
    wide["seeds"] = long.groupby(list(keys[:-1]), sort=False)["n"].min().values
    ordered = [f"{metric}_{stat}" for metric in (F1, *METRICS, SUFFICIENCY)
               for stat in ("mean", "std") if f"{metric}_{stat}" in wide.columns]
    wide = wide[[*keys[:-1], *ordered, "seeds"]]
    by, ascending = rank_column(wide)
    return wide.sort_values(["task", by], ascending=[True, ascending]).reset_index(drop=True)


def rank_column(summary_table: pd.DataFrame) -> tuple[str, bool]:
    """The column a summary is ranked by and whether lower comes first."""
    if f"{RANK_BY}_mean" in summary_table.columns:
        return f"{RANK_BY}_mean", False
    return "val_bce_mean", True


def best_point(summary_table: pd.DataFrame, settings: list[str]) -> pd.DataFrame:
    """Per task, the configuration ranked first (:func:`rank_column`)."""
    by, ascending = rank_column(summary_table)
    grouped = summary_table.groupby("task")[by]
    chosen = grouped.idxmin() if ascending else grouped.idxmax()
    shown = [c for c in (by, "val_bce_mean", "val_auc_mean") if c in summary_table.columns]
    return summary_table.loc[chosen, ["task", "variant", *settings, "checkpoint",
                                      *dict.fromkeys(shown)]].reset_index(drop=True)
