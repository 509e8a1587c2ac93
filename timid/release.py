"""The authors' released benchmark (I3D features of their simulated and real videos).

Layout expected under ``<data root>/release/`` (what ``timid download`` puts
there: the Hugging Face dataset ``nereagallego/TIMID-data`` plus the annotation
files of the authors' ``list/`` folder)::

    release/video_labels.json                {benchmark: {episode id: 0/1}}
    release/<benchmark>/train_list.list      (bridge: train.list) one crop file per line
    release/<benchmark>/test_list.list       (bridge: test.list)
    release/<benchmark>/gt.npy               frame labels of the test videos, list order
    release/<benchmark>/<name>-prompt.npy    (2, 512) CLIP text features: task, mistake
    release/<benchmark>/**/episode_<id>_i3d_<crop>.npy   (T, 1024) per crop, e.g. in features/

Benchmarks: mutex, ordering, bridge, mutex_real, ordering_real (the ``_real``
ones have a test split only). Feature files are found by name anywhere below
the benchmark folder, so the dataset's own sub-folders need no rearranging.
A test video's frame labels are the next ``16 * T`` entries of ``gt.npy``.
"""

from __future__ import annotations

import os
import re
import shutil
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from timid.errors import TimidError
from timid.features.segments import SEGMENT_LENGTH
from timid.io import atomic_path, read_json
from timid.paths import data_root

BENCHMARKS = ("mutex", "ordering", "bridge", "mutex_real", "ordering_real")
SPLITS = ("train", "test")
FEATURE_DIM = 1024
HF_REPO_ID = "nereagallego/TIMID-data"
_CROP_FILE = re.compile(r"^episode_(?P<id>.+)_i3d_(?P<crop>\d+)\.npy$")


def release_dir(root: str | os.PathLike | None = None) -> Path:
    """``<data root>/release``."""
    return data_root(root) / "release"


@dataclass
class ReleaseVideo:
    """One released video: its id, video label, per-crop feature files and (test) frame labels."""

    id: str
    label: int
    feature_paths: list[Path]
    frame_labels: np.ndarray | None = None

    @property
    def num_segments(self) -> int:
        """T, read from the first crop's header without loading it."""
        return int(np.load(self.feature_paths[0], mmap_mode="r").shape[0])

    def load_features(self) -> np.ndarray:
        """``(C, T, 1024)`` float32, crops in crop order."""
        crops = [np.load(path, allow_pickle=False) for path in self.feature_paths]
        for path, crop in zip(self.feature_paths, crops):
            if crop.ndim != 2 or crop.shape != crops[0].shape or crop.shape[1] != FEATURE_DIM:
                raise TimidError(f"{path}: expected ({crops[0].shape[0]}, {FEATURE_DIM}) like "
                                 f"the video's other crops, got {crop.shape}")
        return np.stack(crops).astype(np.float32, copy=False)


def _benchmark_dir(root, benchmark: str) -> Path:
    if benchmark not in BENCHMARKS:
        raise TimidError(f"unknown release benchmark {benchmark!r} (choose from: "
                         f"{', '.join(BENCHMARKS)})")
    folder = release_dir(root) / benchmark
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder}: release benchmark not found; run `timid download`")
    return folder


def _list_file(folder: Path, split: str) -> Path:
    if split not in SPLITS:
        raise ValueError(f"split must be one of {SPLITS}, got {split!r}")
    for name in (f"{split}_list.list", f"{split}.list"):
        if (folder / name).is_file():
            return folder / name
    raise FileNotFoundError(f"{folder}: no {split}_list.list or {split}.list "
                            f"(the real-robot benchmarks have a test split only)")


def _parse_list(path: Path) -> dict[str, list[tuple[int, str]]]:
    """Episode id -> [(crop, file name)] in list order."""
    videos: dict[str, list[tuple[int, str]]] = {}
    for number, line in enumerate(path.read_text().splitlines(), 1):
        if not line.strip():
            continue
        name = Path(line.strip()).name
        match = _CROP_FILE.match(name)
        if match is None:
            raise TimidError(f"{path}:{number}: {name!r} is not episode_<id>_i3d_<crop>.npy")
        videos.setdefault(match["id"], []).append((int(match["crop"]), name))
    return videos


def _index_features(folder: Path) -> dict[str, Path]:
    found: dict[str, list[Path]] = defaultdict(list)
    for path in folder.rglob("episode_*_i3d_*.npy"):
        found[path.name].append(path)
    duplicates = [paths for paths in found.values() if len(paths) > 1]
    if duplicates:
        raise TimidError(f"{folder}: feature file found twice: {duplicates[0]}")
    return {name: paths[0] for name, paths in found.items()}


def _video_labels(root, benchmark: str) -> dict[str, int]:
    path = release_dir(root) / "video_labels.json"
    labels = read_json(path)
    if benchmark not in labels:
        raise TimidError(f"{path}: no video labels for {benchmark!r}")
    return labels[benchmark]


def load_release_split(root, benchmark: str, split: str) -> list[ReleaseVideo]:
    """The videos of one split of a released benchmark, in list order."""
    folder = _benchmark_dir(root, benchmark)
    list_path = _list_file(folder, split)
    crops = _parse_list(list_path)
    index = _index_features(folder)
    labels = _video_labels(root, benchmark)
    videos = []
    for episode, entries in crops.items():
        missing = [name for _, name in entries if name not in index]
        if missing:
            raise FileNotFoundError(f"{folder}: feature file {missing[0]} listed in "
                                    f"{list_path.name} not found ({len(missing)} missing "
                                    f"for episode {episode})")
        if episode not in labels:
            raise TimidError(f"{release_dir(root) / 'video_labels.json'}: no label for "
                             f"{benchmark} episode {episode}")
        ordered = [index[name] for _, name in sorted(entries)]
        videos.append(ReleaseVideo(id=episode, label=int(labels[episode]), feature_paths=ordered))
    if split == "test":
        _attach_frame_labels(folder / "gt.npy", videos)
    return videos


def _attach_frame_labels(gt_path: Path, videos: list[ReleaseVideo]) -> None:
    if not gt_path.is_file():
        raise FileNotFoundError(f"{gt_path}: frame ground truth not found")
    gt = np.load(gt_path, allow_pickle=False)
    lengths = [SEGMENT_LENGTH * video.num_segments for video in videos]
    if sum(lengths) != len(gt):
        raise TimidError(f"{gt_path}: {len(gt)} frame labels, but the test features add up to "
                         f"{sum(lengths)} frames (16 per segment)")
    offsets = np.cumsum([0] + lengths)
    for video, start, stop in zip(videos, offsets[:-1], offsets[1:]):
        video.frame_labels = gt[start:stop].astype(np.uint8)


def load_release_prompts(root, benchmark: str) -> np.ndarray:
    """``(2, 512)`` float32 CLIP text features of the benchmark: task prompt, mistake prompt."""
    folder = _benchmark_dir(root, benchmark)
    candidates = sorted(folder.glob("*-prompt.npy"))
    if len(candidates) != 1:
        raise FileNotFoundError(f"{folder}: expected one <name>-prompt.npy, found "
                                f"{[p.name for p in candidates]}")
    prompts = np.load(candidates[0], allow_pickle=False)
    if prompts.shape != (2, 512):
        raise TimidError(f"{candidates[0]}: expected shape (2, 512), got {prompts.shape}")
    return prompts.astype(np.float32)


def fetch_release(root=None, source: str | os.PathLike | None = None) -> Path:
    """Put the release under ``<data root>/release``: from ``source`` (a folder) or the hub.

    A local copy is written file by file through :func:`timid.io.atomic_path`,
    so an interrupted copy leaves no partial file.
    """
    target = release_dir(root)
    if source is None:
        from huggingface_hub import snapshot_download

        try:
            snapshot_download(repo_id=HF_REPO_ID, repo_type="dataset", local_dir=target)
        except Exception as err:  # network, auth or missing repo: the user's fix is the same
            raise TimidError(f"could not download {HF_REPO_ID} into {target} "
                             f"({type(err).__name__}: {err}); pass --source DIR "
                             f"with a local copy") from None
        return target
    source = Path(source)
    if not source.is_dir():
        raise FileNotFoundError(f"{source}: source folder not found")
    files = [path for path in sorted(source.rglob("*")) if path.is_file()]
    if not files:
        raise TimidError(f"{source}: source folder holds no file")
    for path in files:
        with atomic_path(target / path.relative_to(source)) as tmp:
            shutil.copyfile(path, tmp)
    return target
