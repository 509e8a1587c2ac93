"""Figures and tables of a generated dataset (used by notebook 01)."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from sklearn.metrics import roc_auc_score

from timid import paths
from timid.io import read_json
from timid.manifest import Episode, Manifest
from timid.sim.layouts import LAYOUTS, PROXIMITY_RADIUS, Layout, depot_slots
from timid.sim.motion import object_reach
from timid.sim.probe import STATISTICS
from timid.sim.record import Renderer, read_video
from timid.sim.world import SIM_LOOK, World
from timid.specs import TASKS

OBJECT_COLOURS = {"lion": "orange", "ball": "lime"}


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


def _staged_poses(layout: Layout, n_robots: int) -> np.ndarray:
    """Robot 0 stopped at the lion, robot 1 at the ball (as a visit leaves them), the others at the depot."""
    poses = np.c_[depot_slots(layout, n_robots), np.full(n_robots, np.pi / 2)]
    for robot, (label, x, y) in enumerate(layout.objects[:n_robots]):
        towards = np.arctan2(-y, -x)  # the side facing the arena's centre
        poses[robot] = (x + object_reach(label) * np.cos(towards), y + object_reach(label) * np.sin(towards),
                        towards + np.pi)
    return poses


def object_pixels(layout: int, view: str, size: int) -> dict[str, tuple[float, float]]:
    """Where each object of layout ``layout`` stands in ``view``'s frames of ``size`` pixels:
    the (column, row) of its foot on the floor, by the renderer's own camera."""
    with World(LAYOUTS[layout], 1) as world:
        renderer = Renderer(world, size)
        return {label: tuple(float(v) for v in renderer.project(view, [(x, y, 0.0)])[0])
                for label, x, y in LAYOUTS[layout].objects}


def label_overlay(layouts: tuple[Layout, ...] = LAYOUTS, views=("top", "side_a", "side_b"), size: int = 224):
    """Rendered frames of every layout with the label geometry projected on top.

    Rings: where a robot's centre makes the object's proposition true (the
    proximity radius around the layout position, on the floor); crosses: the
    layout positions; dots: depot slots; x: decoys. A robot stands at each
    object as a visit leaves it, so each ring must hold a robot.
    """
    fig, axes = plt.subplots(len(layouts), len(views), figsize=(3.0 * len(views), 3.0 * len(layouts)),
                             squeeze=False)
    circle = np.linspace(0, 2 * np.pi, 90)
    for row, layout in zip(axes, layouts):
        with World(layout, 3) as world:
            world.set_robot_poses(_staged_poses(layout, 3))
            renderer = Renderer(world, size)
            for ax, view in zip(row, views):
                ax.imshow(renderer.render(view))
                for label, x, y in layout.objects:
                    ring = np.c_[x + PROXIMITY_RADIUS * np.cos(circle), y + PROXIMITY_RADIUS * np.sin(circle),
                                 np.zeros_like(circle)]
                    uv = renderer.project(view, ring)
                    ax.plot(uv[:, 0], uv[:, 1], color=OBJECT_COLOURS[label], lw=1.2)
                    centre = renderer.project(view, [(x, y, 0.0)])[0]
                    ax.plot(*centre, "+", color="black", ms=9, mew=1.5)
                slots = renderer.project(view, np.c_[depot_slots(layout, 6), np.zeros(6)])
                ax.plot(slots[:, 0], slots[:, 1], ".", color="black", ms=3)
                decoys = renderer.project(view, np.c_[np.array(layout.decoys), np.zeros(len(layout.decoys))])
                ax.plot(decoys[:, 0], decoys[:, 1], "x", color="dimgray", ms=6)
                ax.set_xlim(0, size)
                ax.set_ylim(size, 0)
                ax.set_title(f"{layout.name} · {view}", fontsize=9)
                ax.axis("off")
    fig.tight_layout()
    return fig


def domain_pairs(manifest: Manifest, ep: Episode, root=None, at=(0.2, 0.5, 0.8), size: int | None = None):
    """A shifted execution beside the same moments rendered as simulation (top and side view)."""
    trace = read_json(paths.trace_path(manifest.name, ep.id, root))
    poses = np.asarray(trace["positions"])
    shifted = read_video(paths.video_path(manifest.name, ep.id, ep.views[0], root))
    size = size or shifted.shape[1]
    layout = LAYOUTS[ep.layout]
    picks = [int(a * (len(poses) - 1)) for a in at]
    fig, axes = plt.subplots(len(picks), 3, figsize=(8.4, 2.8 * len(picks)), squeeze=False)
    with World(layout, poses.shape[1], SIM_LOOK) as world:
        renderer = Renderer(world, size)
        for row, frame in zip(axes, picks):
            world.set_robot_poses(poses[frame])
            images = [(shifted[frame], f"shifted · {ep.views[0]}"),
                      (renderer.render("top"), "sim · top"),
                      (renderer.render("side_a"), "sim · side_a")]
            for ax, (image, title) in zip(row, images):
                ax.imshow(image)
                ax.set_title(f"{title} · frame {frame}", fontsize=8)
                ax.axis("off")
    fig.tight_layout()
    return fig


def probe_figure(table: pd.DataFrame, scores: dict[str, float], bound: float = 0.65):
    """ROC-AUC of each order-free statistic alone and of all of them (cross-validated), per task."""
    tasks = sorted(scores)
    fig, axes = plt.subplots(1, len(tasks), figsize=(4.2 * len(tasks), 3.6), squeeze=False, sharey=True)
    for ax, task in zip(axes[0], tasks):
        rows = table[table["task"] == task]
        single = [roc_auc_score(rows["label"], rows[name]) for name in STATISTICS]
        names = list(STATISTICS) + ["all (logistic, CV)"]
        values = single + [scores[task]]
        ax.barh(names, values, color=["tab:gray"] * len(single) + ["tab:blue"])
        ax.axvline(0.5, color="black", lw=0.8)
        ax.axvline(bound, color="tab:red", ls="--", lw=0.8, label=f"bound {bound}")
        ax.set_xlim(0.2, 1.0)
        ax.set_xlabel("ROC-AUC, mistake vs normal")
        ax.set_title(f"{task}: {scores[task]:.2f} ({len(rows)} executions)", fontsize=9)
    axes[0][0].legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    return fig


def _state(propositions: list[str]) -> str:
    """A frame's contact state in words: its propositions, or ``no contact``."""
    return " + ".join(propositions) if propositions else "no contact"


def arm_moments(trace: dict, labels: np.ndarray) -> list[int]:
    """Two frames of an arm episode: the middle of its ``close`` phase (the grasp) and the
    middle of its mistake frames, or of its ``due`` frames (carry and lower) when it has none."""
    phases = np.asarray(trace["phases"])
    due = np.flatnonzero(["due" in frame for frame in trace["propositions"]])
    later = np.flatnonzero(labels) if labels.any() else due
    grasp = np.flatnonzero(phases == "close")
    return [int(grasp[len(grasp) // 2]) if len(grasp) else 0,
            int(later[len(later) // 2]) if len(later) else len(phases) - 1]


def arm_frame_grid(manifest: Manifest, episodes: list[Episode], root=None):
    """Arm episodes at the grasp and at the mistake (or the carry): one row per (episode,
    moment), its views side by side, titled with the frame's label and contact state."""
    columns = max(len(ep.views) for ep in episodes)
    fig, axes = plt.subplots(2 * len(episodes), columns, squeeze=False,
                             figsize=(2.6 * columns, 2.7 * 2 * len(episodes)))
    for k, ep in enumerate(episodes):
        trace = read_json(paths.trace_path(manifest.name, ep.id, root))
        labels = np.load(paths.labels_path(manifest.name, ep.id, root))
        videos = {view: read_video(paths.video_path(manifest.name, ep.id, view, root)) for view in ep.views}
        kind = f"mistake: {trace['mistake']}" if ep.label else "normal"
        for row, index in zip(axes[2 * k:2 * k + 2], arm_moments(trace, labels)):
            for ax in row:
                ax.axis("off")
            for ax, view in zip(row, ep.views):
                ax.imshow(videos[view][index])
                ax.set_title(f"{ep.id} ({kind}), {view}\nframe {index}, {trace['phases'][index]}: "
                             f"{'MISTAKE' if labels[index] else 'ok'}\n{_state(trace['propositions'][index])}",
                             fontsize=7)
    fig.tight_layout()
    return fig
