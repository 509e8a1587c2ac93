"""Why TIMID's F1 varies over seeds: where its segment scores go when it learns from video labels.

TIMID is trained with each loss of :data:`LOSSES` and several seeds on the ``trace`` backbone
(perfect perception, :mod:`timid.features.trace`), where what varies is the model and its loss,
not what the features hold, and on the profile's own video backbone, where the features are
what a camera gives. Every run is read three ways:

* **validation, with video labels only**: the kept checkpoint's video-level ROC-AUC, what
  training chooses by, and the evidence's sufficiency (:func:`evidence_sufficiency`): do the
  segments a mistake video is blamed for, played alone, still read as a mistake?
* **validation and test, with frame labels**: the paper's segment F1 (:mod:`timid.metrics`);
* **where the scores go** (test, mistake videos): the share of mistake segments scored at or
  above one half (``hit``), the share of the other segments of those videos scored so
  (``spill``), and the mode it makes (:func:`failure_mode`): ``localised``, ``smeared`` (the
  whole mistake video flagged) or ``misplaced`` (fewer than half of the mistake segments flagged: the
  flags elsewhere, or hardly any).

``python -m timid.experiments.stability --profile default`` trains the runs under
``<data root>/runs/stability/<backbone>/<loss>`` (finished runs are read back) and writes
``book/tables/stability_<profile>.csv``, one row a run.
"""

from __future__ import annotations

import argparse
import itertools
import os
from pathlib import Path

import numpy as np
import pandas as pd

from timid.evidence import FLAGGED, evidence_sufficiency
from timid.metrics import VideoScores, evaluate_scores, video_metrics

PERFECT = "trace"  # the backbone of perfect perception
#: The study's recipe, the default profile's before the propositions features: lr 5e-5, one
#: training a run (``restarts`` 1).
STUDIED = {"lr": 5e-5, "contrastive_weight": 1.0, "sparsity_weight": 0.0, "restarts": 1,
           "patience": None}
#: The losses compared: the paper's, without its contrastive term, and the paper's plus a
#: sparsity prior on the mistake videos' segment probabilities (Sultani et al., 2018).
LOSSES: dict[str, dict[str, float]] = {
    "paper": STUDIED,
    "no_contrastive": STUDIED | {"contrastive_weight": 0.0},
    "sparsity": STUDIED | {"sparsity_weight": 1.0},
}
#: ``--recipe``: the profile's own recipe as it is (its ``restarts`` included)
RECIPE = {"profile": {}}
HIT_AT_LEAST = 0.5  # a run flags at least half of the mistake segments ...
SPILL_AT_MOST = 0.2  # ... and at most a fifth of the other segments of mistake videos


def localisation(videos: list[VideoScores]) -> dict[str, float]:
    """``hit`` and ``spill`` of the mistake videos of ``videos`` (see the module docstring)."""
    mistake, other = [], []
    for video in videos:
        if not video.label:
            continue
        truth = video.segment_ground_truth().astype(bool)
        flagged = np.asarray(video.probabilities) >= FLAGGED
        mistake.append(flagged[truth])
        other.append(flagged[~truth])
    if not mistake:
        raise ValueError("no mistake video to read the localisation of")
    return {"hit": float(np.concatenate(mistake).mean()),
            "spill": float(np.concatenate(other).mean())}


def failure_mode(hit: float, spill: float) -> str:
    """``localised``, ``smeared`` or ``misplaced`` from :func:`localisation`'s shares."""
    if hit < HIT_AT_LEAST:
        return "misplaced"
    return "localised" if spill <= SPILL_AT_MOST else "smeared"


def run_row(record: dict, data_root: str | os.PathLike | None = None) -> dict:
    """One finished run read three ways (validation video AUC and F1, test F1 and mode); its
    features are those of the backbone it was trained on."""
    from timid.data import LoadedVideo, manifest_videos
    from timid.engine import score_items
    from timid.experiments.grid import load_cell

    cell = record["cell"]
    loaded = load_cell(record, data_root)
    videos = [LoadedVideo.of(item) for item in manifest_videos(
        cell["dataset"], cell["task"], "val", record["options"]["backbone"], data_root)]
    validation, _ = score_items(loaded.module, videos)
    where = localisation(loaded.scores["sim"])
    return {"task": cell["task"], "seed": cell["seed"],
            "val_video_auc": video_metrics(validation)["video_roc_auc"],
            "val_sufficiency": evidence_sufficiency(
                loaded.module, videos, [v.probabilities for v in validation]),
            "val_f1": evaluate_scores(validation)["F1"], "test_f1": record["test"]["sim"]["F1"],
            **where, "mode": failure_mode(where["hit"], where["spill"])}


def backbones(profile: str) -> tuple[str, ...]:
    """What the study trains on: perfect perception, then the profile's video backbone."""
    from timid.profiles import get_profile

    return PERFECT, get_profile(profile).features.backbone


def stability_table(profile: str, seeds: int, runs: str | os.PathLike,
                    data_root: str | os.PathLike | None = None, jobs: int | None = None,
                    on: tuple[str, ...] | None = None,
                    losses: dict[str, dict[str, float]] = LOSSES) -> pd.DataFrame:
    """Train (or read back) TIMID for every backbone of ``on`` (default :func:`backbones`),
    loss of ``losses``, task and seed; one row a run."""
    from timid.experiments.grid import grid, run_records
    from timid.profiles import get_profile

    tasks = get_profile(profile).dataset.tasks
    cells = grid([profile], [("timid", "full")], tasks, range(seeds))
    rows = []
    for backbone in on or backbones(profile):
        for loss, overrides in losses.items():
            records = run_records(cells, Path(runs) / backbone / loss, profile, data_root,
                                  {"backbone": backbone, **overrides}, jobs=jobs)
            rows += [{"backbone": backbone, "loss": loss, **run_row(record, data_root)}
                     for record in records]
    return pd.DataFrame(rows)


def configurations(table: pd.DataFrame) -> list[str]:
    """The columns that name a configuration of a run table: its backbone (when it has one),
    loss and task."""
    return [c for c in ("backbone", "loss", "task") if c in table.columns]


def summary(table: pd.DataFrame) -> pd.DataFrame:
    """Per configuration (:func:`configurations`): test F1 mean and spread (sample std) over
    seeds, and the runs of each mode."""
    keys = configurations(table)
    out = table.groupby(keys, sort=False)["test_f1"].agg(["mean", "std", "count"]).rename(
        columns={"mean": "test_f1_mean", "std": "test_f1_std", "count": "seeds"})
    modes = table.groupby(keys, sort=False)["mode"].value_counts().unstack(fill_value=0)
    return out.join(modes).reset_index()


def best_of(table: pd.DataFrame, restarts: int) -> pd.DataFrame:
    """What choosing among ``restarts`` trainings by validation alone would give: for every
    set of that many seeds of a configuration (:func:`configurations`), the test F1 of the
    one of highest ``val_sufficiency`` (ties to the higher ``val_video_auc``, then the lower
    seed); the mean and spread of those F1 over the sets, per configuration."""
    keys = configurations(table)
    rows = []
    for names, runs in table.groupby(keys, sort=False):
        runs = runs.sort_values("seed")
        for chosen in itertools.combinations(range(len(runs)), restarts):
            group = runs.iloc[list(chosen)]
            pick = group.sort_values(["val_sufficiency", "val_video_auc", "seed"],
                                     ascending=[False, False, True], kind="stable").iloc[0]
            rows.append(dict(zip(keys, names)) | {"test_f1": pick["test_f1"]})
    picked = pd.DataFrame(rows).groupby(keys, sort=False)["test_f1"]
    return picked.agg(["mean", "std", "count"]).rename(
        columns={"mean": "test_f1_mean", "std": "test_f1_std", "count": "sets"}).reset_index()


def findings(table: pd.DataFrame, restarts: int = 3) -> str:
    """What a run table says, per backbone, in sentences: the range of the kept checkpoints'
    validation video ROC-AUC, the runs in each mode, and, per loss, the mean test F1 of one run
    against that of the most sufficient of ``restarts`` (:func:`best_of`; percent)."""
    chosen = best_of(table, restarts).groupby(["backbone", "loss"], sort=False)["test_f1_mean"].mean()
    single = table.groupby(["backbone", "loss"], sort=False)["test_f1"].mean()
    sentences = []
    for backbone, runs in table.groupby("backbone", sort=False):
        modes = runs["mode"].value_counts()
        counted = ", ".join(f"{modes.get(mode, 0)} {mode}" for mode in ("localised", "smeared", "misplaced"))
        losses = "; ".join(f"{loss} {100 * single[(backbone, loss)]:.1f} -> {100 * chosen[(backbone, loss)]:.1f}"
                           for loss in runs["loss"].unique())
        sentences.append(
            f"On `{backbone}` the kept checkpoints' validation video ROC-AUC runs from "
            f"{100 * runs['val_video_auc'].min():.0f} to {100 * runs['val_video_auc'].max():.0f} %, "
            f"and of its {len(runs)} runs {counted}. Mean test F1 over tasks, one run -> the most "
            f"sufficient of {restarts}: {losses}.")
    return " ".join(sentences)


def main(argv=None) -> None:
    from timid import paths
    from timid.io import atomic_write_text

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--profile", default="default")
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--data-root", default=None)
    parser.add_argument("--jobs", type=int, default=None)
    parser.add_argument("--on", nargs="+", default=None, metavar="BACKBONE",
                        help="the backbones to train on (default: the trace, then the profile's)")
    parser.add_argument("--recipe", action="store_true",
                        help="train the profile's own recipe instead of the study's losses "
                             "(table recipe_<profile>.csv)")
    parser.add_argument("--out", default=None, help="the table's file (default: book/tables/"
                                                    "stability_<profile>.csv)")
    args = parser.parse_args(argv)
    study = "recipe" if args.recipe else "stability"
    runs = paths.data_root(args.data_root) / "runs" / study
    table = stability_table(args.profile, args.seeds, runs, args.data_root, args.jobs,
                            tuple(args.on) if args.on else None,
                            RECIPE if args.recipe else LOSSES)
    out = Path(args.out) if args.out else paths.REPO_ROOT / "book" / "tables" / f"{study}_{args.profile}.csv"
    atomic_write_text(out, table.to_csv(index=False))
    print(table.to_string(index=False))
    print(summary(table).to_string(index=False))
    print(f"written: {out}")


if __name__ == "__main__":
    main()
