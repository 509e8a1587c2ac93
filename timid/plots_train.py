"""Figures and tables of a training run, for notebook 03: curves, metrics, scores over time."""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from timid.metrics import VideoScores

PAPER_COLUMNS = ("AP", "AR", "F1")
STANDARD_COLUMNS = ("pr_auc", "roc_auc", "video_roc_auc", "inference_seconds", "videos")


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
                          ("train/contrastive", "train contrastive"), ("val/bce", "val MIL BCE")):
        if column in log:
            losses.plot(log["epoch"], log[column], marker=".", label=label)
    losses.set(xlabel="epoch", ylabel="loss", title="losses")
    losses.legend(fontsize=8)
    if "val/video_auc" in log:
        val.plot(log["epoch"], log["val/video_auc"], marker=".", color="tab:purple")
    val.set(xlabel="epoch", ylabel="ROC-AUC", ylim=(-0.02, 1.02), title="validation video ROC-AUC")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def metrics_table(metrics: dict[str, dict[str, float]]) -> pd.DataFrame:
    """Paper metrics in percent beside the standard ones, one row per test domain."""
    rows = {}
    for domain, values in metrics.items():
        row = {name: 100 * values[name] for name in PAPER_COLUMNS}
        row |= {name: values[name] for name in STANDARD_COLUMNS if name in values}
        rows[domain] = row
    table = pd.DataFrame.from_dict(rows, orient="index")
    return table.rename(columns={"AP": "AP (%)", "AR": "AR (%)", "F1": "F1 (%)"})


def pick_videos(scores: list[VideoScores], count: int = 4) -> list[VideoScores]:
    """Mistake videos first, then normal ones, in a stable order."""
    ordered = sorted(scores, key=lambda v: (-v.label, v.key))
    mistakes = [v for v in ordered if v.label][: (count + 1) // 2]
    normals = [v for v in ordered if not v.label][: count - len(mistakes)]
    return (mistakes + normals)[:count]


def plot_video_scores(videos: list[VideoScores], fps: float | None = None, title: str = ""):
    """Frame mistake probability of each video against its ground truth."""
    fig, axes = plt.subplots(len(videos), 1, figsize=(9, 1.8 * len(videos)), squeeze=False)
    for ax, video in zip(axes[:, 0], videos):
        probs, truth = video.frame_probabilities(), np.asarray(video.frame_labels)
        x = np.arange(len(probs)) / (fps or 1.0)
        ax.fill_between(x, 0, truth, step="post", color="tab:red", alpha=0.25, label="ground truth")
        ax.plot(x, probs, color="tab:green", label="TIMID")
        ax.set(ylim=(-0.05, 1.05), ylabel="p(mistake)")
        ax.set_title(f"{video.key} (video label {video.label})", fontsize=9)
    axes[-1, 0].set_xlabel("time (s)" if fps else "frame")
    axes[0, 0].legend(fontsize=8, loc="upper right")
    fig.suptitle(title)
    fig.tight_layout()
    return fig
