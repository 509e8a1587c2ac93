"""The order-free probe: can a video's label be told without looking at timing?

Per episode, :func:`order_free_statistics` summarises its trace by numbers
that ignore the order of events: the share of frames with a robot at each
object, the number of visits and the longest stay at each object, the idle
share (frames in which no robot moves), the path length of all robots and
the episode length. :func:`probe_auc` fits a logistic regression on them and
reports the cross-validated ROC-AUC per task, folds grouped by execution pair
(the two executions of a pair share their plan content and never sit on both
sides of a fold). Near 0.5 the dataset has no shortcut but timing.
"""

from __future__ import annotations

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

STATISTICS = tuple(f"{kind}_{label}" for label in OBJECTS for kind in ("share", "visits", "longest")) + (
    "idle_share", "path_length", "seconds")


def _runs(mask: np.ndarray) -> np.ndarray:
    """Lengths of the runs of True in a boolean array."""
    edges = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    return np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)


def order_free_statistics(propositions, positions, fps: float) -> dict[str, float]:
    """The order-free statistics of one execution (``propositions``: per frame, the objects visited)."""
    positions = np.asarray(positions, dtype=float)
    stats = {}
    for label in OBJECTS:
        at = np.array([label in frame for frame in propositions])
        runs = _runs(at)
        stats[f"share_{label}"] = float(at.mean())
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
