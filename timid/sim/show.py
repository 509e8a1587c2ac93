"""Figures and tables of a generated dataset (used by notebook 01)."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from timid import paths
from timid.manifest import Episode, Manifest
from timid.sim.record import read_video
from timid.specs import TASKS


def task_table() -> pd.DataFrame:
    """The task library: formulas, mistake formulas and prompts."""
    return pd.DataFrame([{"task": t.name, "formula": t.formula, "mistake formula": t.mistake_formula,
                          "prompt": t.prompt, "mistake prompt": t.mistake_prompt} for t in TASKS.values()])


def split_table(manifest: Manifest, root=None) -> pd.DataFrame:
    """Per task, domain and split: executions per class, frames and mistake share."""
    rows = []
    for ep in manifest.episodes:
        labels = np.load(paths.labels_path(manifest.name, ep.id, root))
        rows.append({"task": ep.task, "domain": ep.domain, "split": ep.split, "label": ep.label,
                     "n_frames": ep.n_frames, "mistake_share": float(labels.mean()),
                     "videos": len(ep.views)})
    df = pd.DataFrame(rows)
    return df.groupby(["task", "domain", "split"]).agg(
        normal=("label", lambda s: int((s == 0).sum())), mistake=("label", "sum"),
        videos=("videos", "sum"), mean_frames=("n_frames", "mean"),
        mistake_share_of_mistakes=("mistake_share", lambda s: float(s[s > 0].mean()) if (s > 0).any() else 0.0),
    ).reset_index()


def plot_balance(table: pd.DataFrame):
    """Bars of normal and mistake executions per (task, domain, split)."""
    names = [f"{r.task}\n{r.domain}/{r.split}" for r in table.itertuples()]
    x = np.arange(len(names))
    fig, ax = plt.subplots(figsize=(max(6, len(names) * 0.9), 3.2))
    ax.bar(x - 0.2, table["normal"], 0.4, label="normal", color="tab:green")
    ax.bar(x + 0.2, table["mistake"], 0.4, label="mistake", color="tab:red")
    ax.set_xticks(x, names, fontsize=8)
    ax.set_ylabel("executions")
    ax.legend()
    fig.tight_layout()
    return fig


def _frame(manifest: Manifest, ep: Episode, view: str, index: int, root) -> np.ndarray:
    return read_video(paths.video_path(manifest.name, ep.id, view, root))[index]


def frame_grid(manifest: Manifest, episodes: list[Episode], root=None, at: float = 0.6):
    """One row per episode, its views side by side: the frame at fraction ``at`` of each video."""
    columns = max(len(ep.views) for ep in episodes)
    fig, axes = plt.subplots(len(episodes), columns, figsize=(2.6 * columns, 2.6 * len(episodes)),
                             squeeze=False)
    for row, ep in zip(axes, episodes):
        for ax in row:
            ax.axis("off")
        for ax, view in zip(row, ep.views):
            ax.imshow(_frame(manifest, ep, view, int(at * (ep.n_frames - 1)), root))
            ax.set_title(f"{ep.id}\n{view} ({'mistake' if ep.label else 'normal'})", fontsize=8)
    fig.tight_layout()
    return fig


def label_timeline(manifest: Manifest, ep: Episode, root=None, view: str | None = None, thumbs: int = 6):
    """Thumbnails of one video above its per-frame mistake labels."""
    view = view or ep.views[0]
    frames = read_video(paths.video_path(manifest.name, ep.id, view, root))
    labels = np.load(paths.labels_path(manifest.name, ep.id, root))
    picks = np.linspace(0, len(frames) - 1, thumbs).astype(int)
    fig = plt.figure(figsize=(2.0 * thumbs, 3.4))
    grid = fig.add_gridspec(2, thumbs, height_ratios=(2.2, 1))
    for i, index in enumerate(picks):
        ax = fig.add_subplot(grid[0, i])
        ax.imshow(frames[index])
        ax.set_title(f"frame {index}" + (" (mistake)" if labels[index] else ""), fontsize=8)
        ax.axis("off")
    ax = fig.add_subplot(grid[1, :])
    ax.fill_between(np.arange(len(labels)), labels, step="mid", color="tab:red", alpha=0.6)
    ax.set_xlim(0, len(labels) - 1)
    ax.set_ylim(0, 1.05)
    ax.set_yticks([0, 1], ["ok", "mistake"])
    ax.set_xlabel("frame")
    ax.set_title(f"{ep.id} ({view}): frame labels", fontsize=9)
    fig.tight_layout()
    return fig


def length_histogram(manifest: Manifest, root=None):
    """Histogram of the share of mistake frames in mistake executions, per task."""
    fig, ax = plt.subplots(figsize=(5, 3))
    for task in sorted({ep.task for ep in manifest.episodes}):
        shares = [np.load(paths.labels_path(manifest.name, ep.id, root)).mean()
                  for ep in manifest.select(task=task) if ep.label == 1]
        ax.hist(shares, bins=np.linspace(0, 0.6, 13), alpha=0.6, label=task)
    ax.set_xlabel("share of frames with the mistake (mistake executions)")
    ax.set_ylabel("executions")
    ax.legend()
    fig.tight_layout()
    return fig
