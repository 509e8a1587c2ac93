"""Figures and tables of a training run: curves per epoch, test metrics."""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib.pyplot as plt
import pandas as pd

from timid.models.base import VAL_AUC, VAL_BCE
from timid.viz.tables import column_name

#: Test metrics that are fractions, shown in percent (the paper's AP, AR, F1 and the AUCs).
PERCENT_COLUMNS = ("AP", "AR", "F1", "pr_auc", "roc_auc", "video_roc_auc")
OTHER_COLUMNS = ("inference_seconds", "videos")


def read_training_log(run_dir: str | os.PathLike) -> pd.DataFrame:
    """One row per epoch from the CSV logs of every attempt (resumed runs add versions)."""
    files = sorted((Path(run_dir) / "logs").glob("version_*/metrics.csv"),
                   key=lambda f: int(f.parent.name.split("_")[1]))
    if not files:
        raise FileNotFoundError(f"{run_dir}: no CSV logs under logs/version_*/metrics.csv")
    log = pd.concat([pd.read_csv(f) for f in files], ignore_index=True)
    return log.groupby("epoch").last().reset_index()


def plot_training_curves(log: pd.DataFrame, title: str = ""):
    """Training losses and validation loss / video ROC-AUC per epoch."""
    fig, (losses, val) = plt.subplots(1, 2, figsize=(10, 3.2))
    for column, label in (("train/loss", "train total"), ("train/bce", "train MIL BCE"),
                          ("train/contrastive", "train contrastive"), (VAL_BCE, "val MIL BCE")):
        if column in log:
            losses.plot(log["epoch"], log[column], marker=".", label=label)
    losses.set(xlabel="epoch", ylabel="loss", title="losses")
    losses.legend(fontsize=8)
    if VAL_AUC in log:
        val.plot(log["epoch"], log[VAL_AUC], marker=".", color="tab:purple")
    val.set(xlabel="epoch", ylabel="ROC-AUC", ylim=(-0.02, 1.02), title="validation video ROC-AUC")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def metrics_table(metrics: dict[str, dict[str, float]]) -> pd.DataFrame:
    """Every test metric, one row per test set: the paper's and the AUCs in percent."""
    rows = {domain: {column_name(name, percent=True): 100 * values[name]
                     for name in PERCENT_COLUMNS if name in values}
            | {column_name(name): values[name] for name in OTHER_COLUMNS if name in values}
            for domain, values in metrics.items()}
    return pd.DataFrame.from_dict(rows, orient="index").rename_axis("test set")
