"""Where everything lives on disk: one function per kind of file.

Layout under the data root (``$TIMID_DATA``, default ``./data``)::

    <dataset>/manifest.json
    <dataset>/videos/<episode>__<view>.mp4
    <dataset>/labels/<episode>.npy             uint8 (n_frames,)
    <dataset>/traces/<episode>.json
    features/<dataset>/<backbone>/<episode>__<view>.npy   (T, D) or (C, T, D)
    features/<dataset>/<backbone>/<episode>__<view>.json  metadata
    features/<dataset>/prompts/<encoder>/<task>.npy       (2, D_text)
"""

from __future__ import annotations

import os
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent


def data_root(root: str | os.PathLike | None = None) -> Path:
    """The data root: ``root`` if given, else ``$TIMID_DATA``, else ``./data``."""
    if root is not None:
        return Path(root)
    return Path(os.environ.get("TIMID_DATA", "data"))


def video_key(episode: str, view: str) -> str:
    """Name of one video: an episode seen from one camera."""
    return f"{episode}__{view}"


def episode_of(key: str) -> str:
    """The episode of a video key (:func:`video_key`); a key of no view is its own episode."""
    return key.rsplit("__", 1)[0]


def dataset_dir(dataset: str, root: str | os.PathLike | None = None) -> Path:
    return data_root(root) / dataset


def manifest_path(dataset: str, root: str | os.PathLike | None = None) -> Path:
    return dataset_dir(dataset, root) / "manifest.json"


def video_path(dataset: str, episode: str, view: str, root=None) -> Path:
    return dataset_dir(dataset, root) / "videos" / f"{video_key(episode, view)}.mp4"


def labels_path(dataset: str, episode: str, root=None) -> Path:
    return dataset_dir(dataset, root) / "labels" / f"{episode}.npy"


def trace_path(dataset: str, episode: str, root=None) -> Path:
    return dataset_dir(dataset, root) / "traces" / f"{episode}.json"


def features_dir(dataset: str, backbone: str, root=None) -> Path:
    return data_root(root) / "features" / dataset / backbone


def feature_path(dataset: str, backbone: str, episode: str, view: str, root=None) -> Path:
    return features_dir(dataset, backbone, root) / f"{video_key(episode, view)}.npy"


def metadata_path(array_path: str | os.PathLike) -> Path:
    """The JSON beside a feature array."""
    return Path(array_path).with_suffix(".json")


def prompt_feature_path(dataset: str, encoder: str, task: str, root=None) -> Path:
    return data_root(root) / "features" / dataset / "prompts" / encoder / f"{task}.npy"


def runs_dir(root: str | os.PathLike | None = None) -> Path:
    """Checkpoints and metrics: ``$TIMID_RUNS`` or ``./runs``."""
    if root is not None:
        return Path(root)
    return Path(os.environ.get("TIMID_RUNS", "runs"))
