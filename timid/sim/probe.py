"""The order-free probe: can a video's label be told without looking at timing?

Per episode, :func:`order_free_statistics` summarises its trace by numbers
that ignore the order of events: per object, the robot-frames spent there
(per frame of the episode), the number of visits and the longest stay, each
visit being one robot's stretch of frames there; the idle share (frames in
which no robot moves), the path length of all robots and the episode length.
Counting per robot keeps overlapping visits of one object (what the exclusive
task is about) from changing the numbers; without overlaps they are those of
the union "some robot at the object". A trace without per-robot propositions
(:mod:`timid.sim.propositions`) is read as one robot. :func:`probe_auc` fits a logistic regression on them and
reports the cross-validated ROC-AUC per task, folds grouped by execution pair
(the two executions of a pair share their plan content and never sit on both
sides of a fold). Near 0.5 the dataset has no shortcut but timing.
:func:`simulated_table` gives the rows of a configuration's executions without
rendering any video, so a task can be probed before its dataset is made.
"""

from __future__ import annotations

import itertools

import numpy as np
import pandas as pd
from sklearn.linear_model import LogisticRegression
from sklearn.metrics import roc_auc_score
from sklearn.model_selection import StratifiedGroupKFold, cross_val_predict
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from timid import paths
from timid.io import read_json
from timid.sim.motion import idle_frames
from timid.sim.objects import OBJECTS
from timid.sim.propositions import robot_at, run_lengths

STATISTICS = tuple(f"{kind}_{label}" for label in OBJECTS for kind in ("share", "visits", "longest")) + (
    "idle_share", "path_length", "seconds")


def robots_at(label: str, propositions, robots: int) -> np.ndarray:
    """(frames, robots) booleans: which robot is at ``label`` in each frame; one column of the
    union ``label`` when the trace holds no per-robot proposition of it."""
    at = np.array([[robot_at(label, r) in frame for r in range(robots)] for frame in propositions])
    if not at.any():
        return np.array([[label in frame] for frame in propositions])
    return at


def order_free_statistics(propositions, positions, fps: float) -> dict[str, float]:
    """The order-free statistics of one execution (``propositions``: per frame, the trace's
    propositions; ``positions``: (frames, robots, >= 2))."""
    positions = np.asarray(positions, dtype=float)
    stats = {}
    for label in OBJECTS:
        at = robots_at(label, propositions, positions.shape[1])
        runs = np.concatenate([run_lengths(column) for column in at.T])
        stats[f"share_{label}"] = float(at.sum() / len(at))
        stats[f"visits_{label}"] = float(len(runs))
        stats[f"longest_{label}"] = float(runs.max() / fps) if len(runs) else 0.0
    stats["idle_share"] = float(idle_frames(positions).mean())
    stats["path_length"] = float(np.linalg.norm(np.diff(positions[:, :, :2], axis=0), axis=-1).sum())
    stats["seconds"] = len(propositions) / fps
    return stats


def probe_auc(table: pd.DataFrame, folds: int = 5, seed: int = 0) -> dict[str, float]:
    """Cross-validated ROC-AUC of a logistic regression on :data:`STATISTICS`, per task.

    ``table`` has one row per execution with columns ``task``, ``label``,
    ``group`` (the execution pair) and the statistics.
    """
    scores = {}
    for task, rows in table.groupby("task", sort=True):
        model = make_pipeline(StandardScaler(), LogisticRegression(max_iter=1000))
        groups = rows["group"].nunique()
        split = StratifiedGroupKFold(n_splits=min(folds, groups), shuffle=True, random_state=seed)
        x, y = rows[list(STATISTICS)].to_numpy(), rows["label"].to_numpy()
        p = cross_val_predict(model, x, y, groups=rows["group"].to_numpy(), cv=split,
                              method="predict_proba")[:, 1]
        scores[str(task)] = float(roc_auc_score(y, p))
    return scores


def episode_table(manifest, root=None, domain: str = "sim") -> pd.DataFrame:
    """One row per execution of ``domain``: task, label, pair group and order-free statistics."""
    rows = []
    for ep in manifest.select(domain=domain):
        trace = read_json(paths.trace_path(manifest.name, ep.id, root))
        rows.append({"episode": ep.id, "task": ep.task, "label": ep.label,
                     "group": f"{ep.layout}-{ep.plan // 2}",
                     **order_free_statistics(trace["propositions"], trace["positions"], trace["fps"])})
    return pd.DataFrame(rows)


#: The two jobs of a pair share one simulation (:func:`timid.sim.generate.pair_executions`):
#: a worker takes them together.
PAIR = 2


def closest_robots(positions: np.ndarray) -> float:
    """The smallest centre distance of any two robots over an execution (``(frames, robots,
    >= 2)``), in metres; ``inf`` with one robot."""
    xy = np.asarray(positions, dtype=float)[:, :, :2]
    pairs = list(itertools.combinations(range(xy.shape[1]), 2))
    if not pairs:
        return float("inf")
    return float(min(np.linalg.norm(xy[:, i] - xy[:, j], axis=-1).min() for i, j in pairs))


def simulated_row(job, config) -> dict:
    """One execution simulated without a camera: :func:`episode_table`'s row with the layout,
    the frame count and the closest two robots came (metres)."""
    from timid.sim.generate import simulate

    _, poses, trace, _ = simulate(job, config)
    positions = np.round(poses, 4)
    return {"episode": job.id, "task": job.task, "layout": job.layout, "label": job.label,
            "group": f"{job.layout}-{job.plan // 2}", "frames": len(trace),
            "closest_robots": closest_robots(positions),
            **order_free_statistics(trace, positions, config.fps)}


def simulated_table(config, seed: int = 0, layouts: tuple[int, ...] | None = None,
                    workers: int = 1, progress: bool = False) -> pd.DataFrame:
    """:func:`simulated_row` of every simulated (not shifted) execution ``config`` (a
    :class:`timid.sim.config.DatasetConfig`) plans with ``seed`` (those of ``layouts``, default
    all), in plan order: the same plans, schedules and checks as generation, no rendering;
    ``workers`` processes, each taking the two executions of a pair together."""
    from tqdm.auto import tqdm

    from timid.executors import LocalExecutor
    from timid.sim.episodes import plan_jobs

    calls = [(job, config) for job in plan_jobs(config, seed)
             if job.domain == "sim" and (layouts is None or job.layout in layouts)]
    rows = dict(tqdm(LocalExecutor(workers, chunk=PAIR).run(simulated_row, calls), total=len(calls),
                     unit="execution", desc="sampled", disable=not progress))
    return pd.DataFrame([rows[index] for index in range(len(calls))])
