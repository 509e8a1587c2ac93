"""Where everything lives on disk: one function per kind of file.

Layout under the data root (``$TIMID_DATA``, default ``./data``)::

    <dataset>/manifest.json
    <dataset>/videos/<episode>__<view>.mp4
    <dataset>/labels/<episode>.npy             uint8 (n_frames,)
    <dataset>/traces/<episode>.json
    features/<dataset>/<backbone>/<episode>__<view>.npy   (T, D) or (C, T, D)
    features/<dataset>/<backbone>/<episode>__<view>.json  metadata
    features/<dataset>/prompts/<encoder>/<task>.npy       (2, D_text)

Every name that becomes part of a path (dataset, episode, view, task, backbone,
encoder) must match :data:`NAME_PATTERN`: no separator, no ``..``, not absolute;
:func:`check_name` refuses any other with :class:`UnsafeName`.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

from timid.errors import TimidError

REPO_ROOT = Path(__file__).resolve().parent.parent
#: A name safe as one path component: a letter or digit, then letters, digits and ``._+-``.
NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9._+-]{0,99}")


class UnsafeName(TimidError):
    """A name that would not stay one plain component of a path."""


def check_name(name: str, what: str) -> str:
    """``name`` if it matches :data:`NAME_PATTERN`, else :class:`UnsafeName` naming ``what``."""
    if not isinstance(name, str) or NAME_PATTERN.fullmatch(name) is None:
        raise UnsafeName(f"{what} {name!r} is not a safe name (1-100 letters, digits or ._+-, "
                         "starting with a letter or digit: no separator, no '..', not absolute)")
    return name


def data_root(root: str | os.PathLike | None = None) -> Path:
    """The data root: ``root`` if given, else ``$TIMID_DATA``, else ``./data``; not a file."""
    path = Path(root if root is not None else os.environ.get("TIMID_DATA", "data"))
    if path.exists() and not path.is_dir():
        source = "the data root" if root is not None else "the data root ($TIMID_DATA)"
        raise TimidError(f"{path}: {source} is not a folder")
    return path


def check_inside(folder: str | os.PathLike, *parts: str | os.PathLike) -> None:
    """Refuse to write or delete in ``parts`` (folders under ``folder``) when one resolves,
    through a link, outside ``folder``: a file written there would land elsewhere."""
    base = Path(folder).resolve()
    for part in parts:
        real = Path(part).resolve()
        if not real.is_relative_to(base):
            raise TimidError(f"{part}: resolves to {real}, outside {folder}; refusing to write "
                             "or delete there (replace the link with a folder)")


def check_dataset_folders(dataset: str, root: str | os.PathLike | None = None) -> None:
    """Refuse a dataset whose ``videos/``, ``labels/`` or ``traces/`` links outside it, before
    anything there is written or deleted."""
    base = dataset_dir(dataset, root)
    check_inside(base, *(base / part for part in ("videos", "labels", "traces")))


def video_key(episode: str, view: str) -> str:
    """Name of one video: an episode seen from one camera."""
    return f"{check_name(episode, 'episode')}__{check_name(view, 'view')}"


def episode_of(key: str) -> str:
    """The episode of a video key (:func:`video_key`); a key of no view is its own episode."""
    return key.rsplit("__", 1)[0]


def dataset_dir(dataset: str, root: str | os.PathLike | None = None) -> Path:
    return data_root(root) / check_name(dataset, "dataset")


def manifest_path(dataset: str, root: str | os.PathLike | None = None) -> Path:
    return dataset_dir(dataset, root) / "manifest.json"


def video_path(dataset: str, episode: str, view: str, root=None) -> Path:
    return dataset_dir(dataset, root) / "videos" / f"{video_key(episode, view)}.mp4"


def labels_path(dataset: str, episode: str, root=None) -> Path:
    return dataset_dir(dataset, root) / "labels" / f"{check_name(episode, 'episode')}.npy"


def trace_path(dataset: str, episode: str, root=None) -> Path:
    return dataset_dir(dataset, root) / "traces" / f"{check_name(episode, 'episode')}.json"


def dataset_features_dir(dataset: str, root=None) -> Path:
    """``features/<dataset>``: every feature of one dataset, video and prompt."""
    return data_root(root) / "features" / check_name(dataset, "dataset")


def features_dir(dataset: str, backbone: str, root=None) -> Path:
    return dataset_features_dir(dataset, root) / check_name(backbone, "backbone")


def feature_path(dataset: str, backbone: str, episode: str, view: str, root=None) -> Path:
    return features_dir(dataset, backbone, root) / f"{video_key(episode, view)}.npy"


def metadata_path(array_path: str | os.PathLike) -> Path:
    """The JSON beside a feature array."""
    return Path(array_path).with_suffix(".json")


def prompts_dir(dataset: str, encoder: str, root=None) -> Path:
    return dataset_features_dir(dataset, root) / "prompts" / check_name(encoder, "prompt encoder")


def prompt_feature_path(dataset: str, encoder: str, task: str, root=None) -> Path:
    return prompts_dir(dataset, encoder, root) / f"{check_name(task, 'task')}.npy"


def run_dir(runs: str | os.PathLike, dataset: str, task: str, model: str, variant: str,
            seed: int) -> Path:
    """The one layout of a training run's folder: ``<runs>/<dataset>/<task>/<model>/<variant>/seed<k>``
    (a release dataset's ``release:<benchmark>`` as ``release_<benchmark>``)."""
    return Path(runs) / dataset.replace(":", "_") / task / model / variant / f"seed{seed}"


def runs_dir(root: str | os.PathLike | None = None) -> Path:
    """Checkpoints and metrics: ``$TIMID_RUNS`` or ``./runs``."""
    if root is not None:
        return Path(root)
    return Path(os.environ.get("TIMID_RUNS", "runs"))
