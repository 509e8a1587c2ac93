"""The frame-level probe: how far a single frame's simple statistics tell the grasp mistake.

Per frame and view, :func:`frame_statistics` measures the share of pixels of
the food's colour, their centroid (row and column, as shares of the image;
-1 when none is seen) and the frame's mean RGB. :func:`probe_auc` fits a
logistic regression on the frames of the train and val episodes and reports
the frame-level ROC-AUC on the test episodes: what a classifier reaches with
no temporal context and no learnt features.
"""

from __future__ import annotations

import numpy as np
from sklearn.linear_model import LogisticRegression
from sklearn.metrics import roc_auc_score
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from timid import paths
from timid.manifest import Manifest
from timid.sim.record import read_video


def food_mask(frames: np.ndarray) -> np.ndarray:
    """Pixels of the food's orange (saturated, red over green over blue) in RGB frames (..., 3)."""
    r, g, b = (frames[..., i].astype(np.int32) for i in range(3))
    return (r > 100) & (4 * b < r) & (5 * g < 3 * r)


def frame_statistics(frames: np.ndarray) -> np.ndarray:
    """(n_frames, 6) per video: food share, food centroid row and column, mean R, G, B."""
    mask = food_mask(frames)
    n, h, w = mask.shape
    count = mask.sum(axis=(1, 2))
    rows = np.where(count > 0, (mask * np.arange(h)[:, None]).sum(axis=(1, 2)) / np.maximum(count, 1) / h, -1)
    cols = np.where(count > 0, (mask * np.arange(w)[None, :]).sum(axis=(1, 2)) / np.maximum(count, 1) / w, -1)
    return np.column_stack([count / (h * w), rows, cols, frames.mean(axis=(1, 2)) / 255])


def episode_statistics(manifest: Manifest, episode, root=None) -> np.ndarray:
    """(n_frames, 6 x views): the statistics of every view of one episode side by side."""
    return np.hstack([frame_statistics(read_video(paths.video_path(manifest.name, episode.id, view, root)))
                      for view in episode.views])


def probe_auc(manifest: Manifest, root=None) -> float:
    """Frame-level test ROC-AUC of a logistic regression on the frame statistics."""
    data = {"fit": ([], []), "test": ([], [])}
    for ep in manifest.episodes:
        part = data["test" if ep.split == "test" else "fit"]
        part[0].append(episode_statistics(manifest, ep, root))
        part[1].append(np.load(paths.labels_path(manifest.name, ep.id, root)))
    (x_fit, y_fit), (x_test, y_test) = ((np.vstack(x), np.concatenate(y)) for x, y in data.values())
    model = make_pipeline(StandardScaler(), LogisticRegression(max_iter=1000)).fit(x_fit, y_fit)
    return float(roc_auc_score(y_test, model.predict_proba(x_test)[:, 1]))
