"""Looking at features: segment features with labels, their PCA, prompt similarities."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, NamedTuple

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from timid import paths
from timid.features.cache import read_features
from timid.features.segments import segment_labels
from timid.manifest import load_manifest


class SegmentTable(NamedTuple):
    """Segment vectors of a task's videos, one row a segment of one view."""

    features: np.ndarray  # (N, D): the first crop
    labels: np.ndarray  # (N,): the majority of the segment's frame labels, ties positive
    cameras: np.ndarray  # (N,): the view that filmed it, "(shifted)" added in the shifted domain


def segment_table(dataset: str, backbone: str, task: str, root=None,
                  view: str | None = None) -> SegmentTable:
    """All segment vectors of a task's videos (first crop), their labels and cameras."""
    features, labels, cameras = [], [], []
    for episode in load_manifest(dataset, root).select(task=task):
        frame_labels = np.load(paths.labels_path(dataset, episode.id, root))
        for name in episode.views if view is None else [view]:
            try:
                array = read_features(paths.feature_path(dataset, backbone, episode.id, name, root),
                                      backbone)[0]
            except FileNotFoundError:
                continue  # a video that failed to extract is listed in the summary
            seg = segment_labels(frame_labels)
            if len(seg) != len(array):
                raise ValueError(f"{dataset}/{episode.id}: {len(seg)} segment labels for "
                                 f"{len(array)} feature rows of {name}")
            features.append(array)
            labels.append(seg)
            camera = name if episode.domain == "sim" else f"{name} ({episode.domain})"
            cameras.append(np.full(len(seg), camera, dtype=object))
    if not features:
        raise FileNotFoundError(f"no features of task {task!r} in {dataset}/{backbone}")
    return SegmentTable(np.concatenate(features), np.concatenate(labels), np.concatenate(cameras))


def plot_segment_pca(table: SegmentTable, ax, title: str = "", seed: int = 0) -> None:
    """Scatter the first two principal components of the segments: a colour a camera, dots
    for normal segments and crosses for mistake segments."""
    from sklearn.decomposition import PCA
    from sklearn.preprocessing import StandardScaler

    points = PCA(n_components=2, random_state=seed).fit_transform(
        StandardScaler().fit_transform(table.features))
    for colour, camera in zip(plt.cm.tab10.colors, dict.fromkeys(table.cameras)):
        here = table.cameras == camera
        normal, mistake = here & (table.labels == 0), here & (table.labels == 1)
        ax.scatter(points[normal, 0], points[normal, 1], s=7, alpha=0.35, color=colour,
                   label=camera)
        ax.scatter(points[mistake, 0], points[mistake, 1], s=16, alpha=0.8, color=colour,
                   marker="x", linewidths=0.8)
    ax.scatter([], [], s=7, color="grey", label=f"normal ({int((table.labels == 0).sum())})")
    ax.scatter([], [], s=16, color="grey", marker="x",
               label=f"mistake ({int((table.labels == 1).sum())})")
    ax.set(title=title, xlabel="PC 1", ylabel="PC 2")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small", frameon=False)


def prompt_similarity(pairs: Mapping[str, np.ndarray]) -> pd.Series:
    """Cosine similarity between each task's prompt and mistake prompt embeddings."""
    def cosine(pair: np.ndarray) -> float:
        return float(pair[0] @ pair[1] / (np.linalg.norm(pair[0]) * np.linalg.norm(pair[1])))
    return pd.Series({task: cosine(pair) for task, pair in pairs.items()},
                     name="cosine(task prompt, mistake prompt)")


def plot_prompt_similarity(similarity: pd.Series, ax) -> None:
    ax.bar(similarity.index, similarity.values, color="tab:purple")
    for i, value in enumerate(similarity.values):
        ax.text(i, value, f"{value:.3f}", ha="center", va="bottom")
    ax.set(ylim=(min(0.0, similarity.min()), 1.05), ylabel="cosine similarity",
           title="task prompt vs mistake prompt")


def summary_table(summary: Mapping[str, Any]) -> pd.DataFrame:
    """Dimensions and timings of an extraction run, one row a quantity (a table that fits a
    page's column)."""
    meta = summary["metadata"]
    seconds = summary["seconds"]
    values = {
        "backbone": summary["backbone"], "dimension D": meta["dim"], "crops": meta["crops"],
        "input size (px)": meta["input_size"], "frames a segment": meta["frames_per_segment"],
        "videos": summary["videos"], "extracted": len(summary["extracted"]),
        "cached": len(summary["skipped"]), "failed": len(summary["failed"]),
        "seconds": round(seconds, 1),
        "video frames/s": round(summary["video_frames_per_second"], 1),
        "backbone frames/s": round(summary["backbone_frames"] / seconds, 1) if seconds > 0 else 0.0,
    }
    return pd.DataFrame({"quantity": list(values), "value": [str(v) for v in values.values()]})
