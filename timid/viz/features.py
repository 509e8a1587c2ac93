"""Looking at features: segment features with labels, their PCA, prompt similarities."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd

from timid import paths
from timid.features.cache import read_features
from timid.features.segments import segment_labels
from timid.manifest import load_manifest


def segment_table(dataset: str, backbone: str, task: str, root=None,
                  view: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """All segment vectors of a task's videos (first crop) and their segment labels."""
    features, labels = [], []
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
    if not features:
        raise FileNotFoundError(f"no features of task {task!r} in {dataset}/{backbone}")
    return np.concatenate(features), np.concatenate(labels)


def plot_segment_pca(features: np.ndarray, labels: np.ndarray, ax, title: str = "",
                     seed: int = 0) -> None:
    """Scatter the first two principal components, normal segments vs mistake segments."""
    from sklearn.decomposition import PCA
    from sklearn.preprocessing import StandardScaler

    points = PCA(n_components=2, random_state=seed).fit_transform(
        StandardScaler().fit_transform(features))
    for value, name, colour in ((0, "normal", "tab:blue"), (1, "mistake", "tab:red")):
        mask = labels == value
        ax.scatter(points[mask, 0], points[mask, 1], s=8, alpha=0.6, c=colour,
                   label=f"{name} ({int(mask.sum())})")
    ax.set(title=title, xlabel="PC 1", ylabel="PC 2")
    ax.legend(loc="best", fontsize="small")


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
    """One row of dimensions and timings of an extraction run."""
    meta = summary["metadata"]
    return pd.DataFrame([{
        "backbone": summary["backbone"], "D": meta["dim"], "crops": meta["crops"],
        "input size": meta["input_size"], "frames/segment": meta["frames_per_segment"],
        "videos": summary["videos"], "extracted": len(summary["extracted"]),
        "cached": len(summary["skipped"]), "failed": len(summary["failed"]),
        "seconds": round(summary["seconds"], 1),
        "video frames/s": round(summary["video_frames_per_second"], 1),
        "backbone frames/s": round(summary["backbone_frames"] / summary["seconds"], 1)
        if summary["seconds"] > 0 else 0.0,
    }])
