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

import contextlib
import os
import re
import shutil
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from timid.errors import TimidError
from timid.features.segments import SEGMENT_LENGTH
from timid.io import atomic_path, atomic_write_json, read_json, running, sha256_file
from timid.paths import REPO_ROOT, UnsafeName, check_name, data_root

BENCHMARKS = ("mutex", "ordering", "bridge", "mutex_real", "ordering_real")
SPLITS = ("train", "test")
FEATURE_DIM = 1024
PIN_FILE = REPO_ROOT / "data_manifests" / "release.json"
LOCK_NAME = "release-lock.json"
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
    """The benchmark's folder, after checking the release against its download record."""
    if benchmark not in BENCHMARKS:
        raise TimidError(f"unknown release benchmark {benchmark!r} (choose from: "
                         f"{', '.join(BENCHMARKS)})")
    folder = release_dir(root) / benchmark
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder}: release benchmark not found; run `timid download`")
    verify_release(root)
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
        try:
            check_name(match["id"], "episode id")
        except UnsafeName as err:
            raise UnsafeName(f"{path}:{number}: {err}") from None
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
                         f"{sum(lengths)} frames ({SEGMENT_LENGTH} per segment)")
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


def pinned_revision() -> dict[str, Any]:
    """``data_manifests/release.json``: the hub repository and the commit this project trusts."""
    return read_json(PIN_FILE)


def _hub_snapshot(repo_id: str, revision: str, folder: Path) -> str:
    """Download ``revision`` of the dataset repo into ``folder``; returns the commit it resolved to."""
    import huggingface_hub

    commit = huggingface_hub.HfApi().dataset_info(repo_id, revision=revision).sha
    huggingface_hub.snapshot_download(repo_id=repo_id, repo_type="dataset", revision=commit,
                                      local_dir=folder)
    shutil.rmtree(folder / ".cache", ignore_errors=True)  # the hub's own bookkeeping
    return commit


def _copy_tree(source: Path, folder: Path) -> None:
    if not source.is_dir():
        raise FileNotFoundError(f"{source}: source folder not found")
    files = [path for path in sorted(source.rglob("*")) if path.is_file()]
    if not files:
        raise TimidError(f"{source}: source folder holds no file")
    for path in files:
        with atomic_path(folder / path.relative_to(source)) as tmp:
            shutil.copyfile(path, tmp)


def _checksums(folder: Path) -> dict[str, str]:
    return {path.relative_to(folder).as_posix(): sha256_file(path)
            for path in sorted(folder.rglob("*")) if path.is_file() and path.name != LOCK_NAME}


def fetch_release(root=None, source: str | os.PathLike | None = None,
                  revision: str | None = None) -> Path:
    """Put the release under ``<data root>/release``: from ``source`` (a folder) or the hub.

    From the hub, ``revision`` (default: the commit pinned in
    ``data_manifests/release.json``) is resolved to a commit and downloaded.
    The files land in a staging folder beside the target first; their sha256
    (checked against the pin file's, where it lists them) are recorded in
    ``release/release-lock.json`` with where they came from, and only then do
    they move into the release, one rename each. Fetches add up: the hub's
    features and a local folder of annotations make one release. A fetch that fails
    leaves no folder it created.
    """
    target = release_dir(root)
    created = [folder for folder in (target.parent, target) if not folder.exists()]
    for stale in target.parent.glob(".release-*.part"):
        if not running(int(stale.name.split("-")[1].split(".")[0])):
            shutil.rmtree(stale, ignore_errors=True)
    staging = target.parent / f".release-{os.getpid()}.part"
    shutil.rmtree(staging, ignore_errors=True)
    pin = pinned_revision()
    try:
        if source is not None:
            _copy_tree(Path(source), staging)
            origin = {"source": str(Path(source).resolve())}
        else:
            revision = revision or pin.get("revision")
            if not revision:
                raise TimidError(f"{PIN_FILE}: pins no revision of {pin['repo_id']}; pass "
                                 "--revision COMMIT (the commit of the dataset to trust)")
            try:
                commit = _hub_snapshot(pin["repo_id"], revision, staging)
            except Exception as err:  # network, auth, missing repo or revision: the same fix
                raise TimidError(f"could not download {pin['repo_id']} at revision {revision} "
                                 f"into {target} ({type(err).__name__}: "
                                 f"{str(err).splitlines()[0] if str(err) else ''}); pass "
                                 "--source DIR with a local copy") from None
            origin = {"repo_id": pin["repo_id"], "revision": commit}
            expected = pin.get("files", {}) if commit == pin.get("revision") else {}
            fetched = _checksums(staging)
            differ = sorted(rel for rel, digest in expected.items() if fetched.get(rel) != digest)
            if differ:
                raise TimidError(f"{target / differ[0]}: the downloaded file's sha256 differs "
                                 f"from {PIN_FILE} ({len(differ)} file(s) differ or are missing)")
        files = _checksums(staging)
        lock_path = target / LOCK_NAME
        lock = read_json(lock_path) if lock_path.is_file() else {"fetches": [], "files": {}}
        lock["fetches"].append(origin | {"files": len(files)})
        lock["files"].update(files)
        for rel in files:
            (target / rel).parent.mkdir(parents=True, exist_ok=True)
            os.replace(staging / rel, target / rel)
        atomic_write_json(lock_path, lock)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        for folder in reversed(created):
            with contextlib.suppress(OSError):  # only an empty one goes
                folder.rmdir()
        raise
    shutil.rmtree(staging, ignore_errors=True)
    return target


_VERIFIED: set[tuple[str, int, int]] = set()


def verify_release(root=None) -> None:
    """Check every file ``timid download`` fetched against the sha256 it recorded.

    A release without ``release-lock.json`` (put together by hand) has nothing
    to check. Files already verified in this process, unchanged in size and
    time, are not hashed again.
    """
    lock_path = release_dir(root) / LOCK_NAME
    if not lock_path.is_file():
        return
    lock = read_json(lock_path)
    for rel, digest in lock.get("files", {}).items():
        path = release_dir(root) / rel
        if not path.is_file():
            raise TimidError(f"{path}: missing, but {lock_path} records it; run `timid download` "
                             "again")
        stat = path.stat()
        key = (str(path), stat.st_size, stat.st_mtime_ns)
        if key in _VERIFIED:
            continue
        if sha256_file(path) != digest:
            raise TimidError(f"{path}: sha256 differs from the one {lock_path.name} recorded at "
                             "download; run `timid download` again")
        _VERIFIED.add(key)
