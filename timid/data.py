"""Cached features and labels as Lightning data: one "video item" interface, two sources.

A *video item* has ``key``, ``label`` (video level), ``domain``,
``segment_length``, ``video_path`` (the video file, ``None`` where there is none),
``load_features() -> (C, T, D)`` float32 (C crops, 1 when the cache holds
``(T, D)``) and ``load_frame_labels() -> (n_frames,) | None``; a model that reads
features and one that reads frames use the same items, splits and metrics.
Two sources build them:

* a generated dataset: the manifest's episodes, one item per (episode, view),
  features under :func:`timid.paths.feature_path`, frame labels under
  :func:`timid.paths.labels_path`; train on the ``sim`` episodes of the
  ``train`` split, choose the checkpoint on ``val``, test ``sim`` and
  ``shifted`` (zero-shot, the paper's real videos) separately;
* the authors' release (``dataset="release:<benchmark>"``), through
  :mod:`timid.release`; it has no validation split, so one is carved from
  training (stratified, seeded); ``<benchmark>_real`` is the zero-shot test.

Training samples one random crop per video per epoch and, when a video has
more than ``max_seqlen`` segments, averages them into ``max_seqlen`` uniform
bins (all the content is kept, so the video label stays true); evaluation
sees every crop at full length (each model fuses its crops itself). Loaders of
a ``"frames"`` model give the items themselves.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import lightning as L
import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset

from timid import paths, tasksets
from timid.checks import load_labels
from timid.domains import REAL_DOMAIN
from timid.errors import TimidError
from timid.features.cache import check_features, check_prompts, load_prompt_features, read_features, read_metadata
from timid.features.segments import SEGMENT_LENGTH, num_segments
from timid.manifest import DOMAINS, load_manifest

RELEASE_PREFIX = "release:"
TASK_SEPARATOR = "/"  # test sets of a several-task run: "<domain>/<task>"


@dataclass(frozen=True)
class ManifestVideo:
    """One (episode, view) video of a generated dataset."""

    key: str
    label: int
    domain: str
    feature_file: Path
    labels_file: Path
    segment_length: int = SEGMENT_LENGTH
    video_path: Path | None = None
    n_frames: int | None = None  # the manifest's; the frame labels must have as many
    task: str = ""  # the task whose rule the label is about (its prompts are the model's)

    def load_features(self) -> np.ndarray:
        features = read_features(self.feature_file)
        labels = self.load_frame_labels()
        expected = num_segments(len(labels), self.segment_length)
        if features.shape[1] != expected:
            raise TimidError(f"{self.feature_file}: {features.shape[1]} segments but its labels "
                             f"{self.labels_file} have {len(labels)} frames ({expected} segments "
                             f"of {self.segment_length}): features and labels of different lengths")
        return features

    def load_frame_labels(self) -> np.ndarray:
        return load_labels(self.labels_file, self.n_frames)


@dataclass(frozen=True)
class ReleaseItem:
    """A video of the authors' release, adapted from :class:`timid.release.ReleaseVideo`."""

    video: Any
    domain: str = "sim"
    segment_length: int = SEGMENT_LENGTH
    video_path: Path | None = None  # the release ships features only
    task: str = ""

    @property
    def key(self) -> str:
        return str(self.video.id)

    @property
    def label(self) -> int:
        return int(self.video.label)

    def load_features(self) -> np.ndarray:
        return check_features(self.video.load_features(), f"release video {self.key}")

    def load_frame_labels(self) -> np.ndarray | None:
        labels = self.video.frame_labels
        return None if labels is None else np.asarray(labels).astype(np.uint8).ravel()


@dataclass(frozen=True)
class LoadedVideo:
    """A video item held in memory: preloaded features (timing), or a bare video file (predict)."""

    key: str
    label: int
    features: np.ndarray | None = None
    frame_labels: np.ndarray | None = None
    video_path: Path | None = None
    domain: str = ""
    segment_length: int = SEGMENT_LENGTH
    task: str = ""

    @classmethod
    def of(cls, item) -> LoadedVideo:
        """``item`` with its features and frame labels read once."""
        return cls(item.key, item.label, item.load_features(), item.load_frame_labels(),
                   item.video_path, item.domain, item.segment_length, item_task(item))

    def load_features(self) -> np.ndarray:
        if self.features is None:
            raise TimidError(f"video {self.key}: no features were extracted for it")
        return self.features

    def load_frame_labels(self) -> np.ndarray | None:
        return self.frame_labels


@dataclass
class TrainingData:
    """Everything training needs: items per split, prompts and feature metadata.

    ``task`` is a task key (:mod:`timid.tasksets`). A one-task run has its ``prompts``;
    a run over several tasks has ``task_prompts`` too, the ``(2, D_text)`` prompts of every
    task it trains or is tested on, each item naming its ``task``, and its test sets
    are named ``<domain>/<task>`` (:func:`test_set_name`).
    """

    dataset: str
    task: str
    train: list
    val: list
    tests: dict[str, list]
    prompts: np.ndarray  # (2, D_text)
    feature_meta: dict[str, Any] = field(default_factory=dict)
    task_prompts: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def feature_dim(self) -> int:
        return int(self.train[0].load_features().shape[-1])


def check_splits(data: TrainingData, features: bool = True, test: bool = True) -> None:
    """Read the frame labels (and, with ``features``, the features) of every video of every
    split once, the test split's too unless ``test`` is false, so that a bad file stops a run
    before its first epoch instead of after the training."""
    tests = [item for items in data.tests.values() for item in items] if test else []
    for item in [*data.train, *data.val, *tests]:
        item.load_frame_labels()
        if features:
            item.load_features()


def feature_statistics(items: list) -> tuple[np.ndarray, np.ndarray]:
    """Per-dimension mean and standard deviation over every segment (and crop) of ``items``.

    TIMID standardises its input with these training-split statistics: raw
    backbone features vary far less between videos (std ~0.1 per dimension for
    EfficientNet-Lite0) than the unit-amplitude positional encoding added to
    them, which otherwise drowns the signal.
    """
    count, total, squares = 0, 0.0, 0.0
    for item in items:
        rows = np.asarray(item.load_features(), dtype=np.float64)
        rows = rows.reshape(-1, rows.shape[-1])
        count += len(rows)
        total = total + rows.sum(0)
        squares = squares + (rows ** 2).sum(0)
    if count == 0:
        raise TimidError("no training segments to compute feature statistics from")
    mean = total / count
    std = np.sqrt(np.maximum(squares / count - mean ** 2, 0.0))
    return mean.astype(np.float32), np.maximum(std, 1e-3).astype(np.float32)


def manifest_videos(dataset: str, task: str, split: str, backbone: str,
                    root: str | os.PathLike | None = None, domain: str | None = None) -> list:
    """Video items of one split of a generated dataset (one per episode and view)."""
    manifest = load_manifest(dataset, root)
    items = []
    for ep in manifest.select(task=task, split=split, domain=domain):
        for view in ep.views:
            feature_file = paths.feature_path(dataset, backbone, ep.id, view, root)
            length = read_metadata(feature_file).get("segment_length", SEGMENT_LENGTH)
            items.append(ManifestVideo(paths.video_key(ep.id, view), ep.label, ep.domain,
                                       feature_file, paths.labels_path(dataset, ep.id, root),
                                       int(length), paths.video_path(dataset, ep.id, view, root),
                                       ep.n_frames, task))
    return items


def test_set_name(domain: str, task: str | None) -> str:
    """``sim`` for a one-task run's test set, ``sim/mutex`` for one task of a several-task run."""
    return domain if task is None else f"{domain}{TASK_SEPARATOR}{task}"


def manifest_tests(dataset: str, tasks: tuple[str, ...], backbone: str, by_task: bool,
                   root: str | os.PathLike | None = None,
                   domains: tuple[str, ...] = DOMAINS) -> dict[str, list]:
    """The non-empty test sets of ``tasks`` per domain, named by :func:`test_set_name`
    (by domain and task when ``by_task``, else by domain with the tasks' videos together)."""
    tests: dict[str, list] = {}
    for domain in domains:
        for task in tasks:
            name = test_set_name(domain, task if by_task else None)
            tests.setdefault(name, []).extend(
                manifest_videos(dataset, task, "test", backbone, root, domain))
    return {name: items for name, items in tests.items() if items}


def _require(items: list, what: str) -> list:
    if not items:
        raise TimidError(f"{what} is empty: no videos to use")
    return items


def manifest_training_data(dataset: str, task: str, backbone: str, prompt_encoder: str,
                           root: str | os.PathLike | None = None) -> TrainingData:
    """Train/val/test items of a generated dataset (train on sim; test sim and shifted)."""
    where = f"dataset {dataset!r}, task {task!r}"
    train = _require(manifest_videos(dataset, task, "train", backbone, root, "sim"),
                     f"{where}: the train split")
    val = _require(manifest_videos(dataset, task, "val", backbone, root, "sim"),
                   f"{where}: the val split")
    tests = manifest_tests(dataset, (task,), backbone, False, root)
    prompts = load_prompt_features(dataset, prompt_encoder, task, root)
    meta = {"backbone": backbone} | read_metadata(train[0].feature_file)
    meta = meta | {"prompt_encoder": prompt_encoder}
    return TrainingData(dataset, task, train, val, tests, prompts, meta)


def release_training_data(benchmark: str, root: str | os.PathLike, val_fraction: float = 0.2,
                          seed: int = 0) -> TrainingData:
    """Train/val/test items of the authors' release; val is carved from train, stratified."""
    from sklearn.model_selection import train_test_split

    from timid import release

    videos = _require(release.load_release_split(root, benchmark, "train"),
                      f"release {benchmark!r}: the train split")
    labels = [int(v.label) for v in videos]
    train, val = train_test_split(videos, test_size=val_fraction, random_state=seed,
                                  stratify=labels)
    tests = {"sim": [ReleaseItem(v) for v in release.load_release_split(root, benchmark, "test")]}
    try:
        real = release.load_release_split(root, f"{benchmark}_real", "test")
        tests[REAL_DOMAIN] = [ReleaseItem(v, domain=REAL_DOMAIN) for v in real]
    except (FileNotFoundError, TimidError):
        pass
    prompts = check_prompts(release.load_release_prompts(root, benchmark),
                            f"release {benchmark!r} prompts")
    meta = {"backbone": "i3d", "weights": "authors' release", "segment_length": SEGMENT_LENGTH,
            "prompt_encoder": "clip-release"}
    return TrainingData(f"{RELEASE_PREFIX}{benchmark}", benchmark, [ReleaseItem(v) for v in train],
                        [ReleaseItem(v) for v in val], tests, prompts, meta)


def several_tasks_training_data(dataset: str, selection: tasksets.TaskSelection, backbone: str, prompt_encoder: str,
                                root: str | os.PathLike | None = None) -> TrainingData:
    """One run over several tasks (:class:`timid.tasksets.TaskSelection`): the train and val
    videos of its training tasks together, test sets per domain and tested task."""
    per_task = [manifest_training_data(dataset, task, backbone, prompt_encoder, root)
                for task in selection.train]
    train = [item for data in per_task for item in data.train]
    val = [item for data in per_task for item in data.val]
    tests = manifest_tests(dataset, selection.test, backbone, True, root)
    if not tests:
        raise TimidError(f"dataset {dataset!r}: the test split of {', '.join(selection.test)} "
                         "is empty: no videos to use")
    task_prompts = {task: load_prompt_features(dataset, prompt_encoder, task, root)
                    for task in selection.tasks}
    return TrainingData(dataset, selection.key, train, val, tests, per_task[0].prompts,
                        per_task[0].feature_meta, task_prompts)


def dataset_tasks(dataset: str, root: str | os.PathLike | None = None) -> tuple[str, ...]:
    """The tasks a dataset holds: its manifest's episodes' (a release: its benchmark);
    what the task key ``all`` stands for (:mod:`timid.tasksets`)."""
    if dataset.startswith(RELEASE_PREFIX):
        return (dataset[len(RELEASE_PREFIX):],)
    return tuple(dict.fromkeys(ep.task for ep in load_manifest(dataset, root).episodes))


def load_training_data(dataset: str, task: str, backbone: str, prompt_encoder: str,
                       root: str | os.PathLike | None = None, seed: int = 0) -> TrainingData:
    """Either source: ``release:<benchmark>`` or a generated dataset's name; ``task`` is a
    task key (:mod:`timid.tasksets`: one task, several, or one held out)."""
    selection = tasksets.resolve(task, None, lambda: dataset_tasks(dataset, root))
    if selection.single is None:
        if dataset.startswith(RELEASE_PREFIX):
            raise TimidError(f"the release {dataset!r} holds one task: train it with --task "
                             f"{dataset[len(RELEASE_PREFIX):]}, not {task!r}")
        return several_tasks_training_data(dataset, selection, backbone, prompt_encoder, root)
    if dataset.startswith(RELEASE_PREFIX):
        benchmark = dataset[len(RELEASE_PREFIX):]
        if benchmark != task:
            raise TimidError(f"release benchmark {benchmark!r} does not match task {task!r}")
        return release_training_data(benchmark, paths.data_root(root), seed=seed)
    return manifest_training_data(dataset, task, backbone, prompt_encoder, root)


def item_task(item) -> str:
    """The task a video item is labelled for (``""`` for items that do not say)."""
    return getattr(item, "task", "")


def uniform_bins(features: np.ndarray, bins: int | None) -> np.ndarray:
    """Average ``(T, D)`` features into ``bins`` uniform bins along T (when T > bins)."""
    steps = features.shape[0]
    if bins is None or steps <= bins:
        return features
    edges = np.linspace(0, steps, bins + 1).round().astype(int)
    return np.stack([features[a:b].mean(0) for a, b in zip(edges[:-1], edges[1:])])


#: Bytes of features a :class:`FeatureDataset` keeps after their first read (so the epochs
#: after the first read no file while the videos fit; larger splits read the rest each time).
KEPT_FEATURE_BYTES = 1 << 30


class FeatureDataset(Dataset):
    """Training: one random crop per video, at most ``max_seqlen`` steps; eval: all crops."""

    def __init__(self, items: list, training: bool, max_seqlen: int | None,
                 dim: int | None = None) -> None:
        self.items, self.training, self.max_seqlen, self.dim = items, training, max_seqlen, dim
        self.kept: dict[int, np.ndarray] = {}
        self.kept_bytes = 0

    def __len__(self) -> int:
        return len(self.items)

    def __getitem__(self, index: int) -> dict[str, Any]:
        item = self.items[index]
        features = self.features(index)
        if self.training:
            crop = int(torch.randint(features.shape[0], ()).item())
            features = uniform_bins(features[crop], self.max_seqlen)
        return {"features": torch.tensor(features),  # a copy: the kept array stays as read
                "label": item.label, "key": item.key, "task": item_task(item)}

    def features(self, index: int) -> np.ndarray:
        """The checked ``(C, T, D)`` features of video ``index``, kept after the first read
        while :data:`KEPT_FEATURE_BYTES` allow."""
        if index in self.kept:
            return self.kept[index]
        item = self.items[index]
        features = item.load_features()
        if self.dim is not None and features.shape[-1] != self.dim:
            raise TimidError(f"{getattr(item, 'feature_file', f'video {item.key}')}: feature "
                             f"dimension {features.shape[-1]}, expected {self.dim}")
        if self.kept_bytes + features.nbytes <= KEPT_FEATURE_BYTES:
            self.kept[index] = features
            self.kept_bytes += features.nbytes
        return features


def collate_padded(batch: list[dict[str, Any]]) -> dict[str, Any]:
    """Pad ``(T_i, D)`` features to ``(B, max T, D)`` with explicit lengths."""
    lengths = torch.tensor([b["features"].shape[0] for b in batch])
    features = torch.nn.utils.rnn.pad_sequence([b["features"] for b in batch], batch_first=True)
    return {"features": features, "lengths": lengths,
            "labels": torch.tensor([b["label"] for b in batch]),
            "keys": [b["key"] for b in batch], "tasks": [b["task"] for b in batch]}


def collate_video(batch: list[dict[str, Any]]) -> dict[str, Any]:
    """One evaluation video: its crops ``(C, T, D)`` as the batch."""
    (video,) = batch
    crops, steps, _ = video["features"].shape
    return {"features": video["features"], "lengths": torch.full((crops,), steps),
            "labels": torch.tensor([video["label"]]), "keys": [video["key"]],
            "tasks": [video["task"]]}


def collate_items(batch: list) -> dict[str, Any]:
    """A batch of video items as they are (for models that read frames themselves)."""
    return {"items": list(batch), "labels": torch.tensor([item.label for item in batch]),
            "keys": [item.key for item in batch], "tasks": [item_task(item) for item in batch]}


class VideoDataModule(L.LightningDataModule):
    """Train, val and test loaders of one :class:`TrainingData`, in the form a model reads.

    ``inputs="features"``: training gives padded batches (``features``, ``lengths``,
    ``labels``, ``keys``), evaluation one video of C crops per batch;
    ``inputs="frames"``: every loader gives lists of video items (``items``, ``labels``, ``keys``).
    """

    def __init__(self, data: TrainingData, batch_size: int, max_seqlen: int | None = None,
                 dim: int | None = None, inputs: str = "features") -> None:
        super().__init__()
        if inputs not in ("features", "frames"):
            raise ValueError(f"inputs must be 'features' or 'frames', got {inputs!r}")
        self.data, self.batch_size, self.max_seqlen, self.dim = data, batch_size, max_seqlen, dim
        self.inputs = inputs

    def train_dataloader(self) -> DataLoader:
        if self.inputs == "frames":
            return DataLoader(self.data.train, batch_size=self.batch_size, shuffle=True,
                              collate_fn=collate_items)
        dataset = FeatureDataset(self.data.train, True, self.max_seqlen, self.dim)
        return DataLoader(dataset, batch_size=self.batch_size, shuffle=True,
                          collate_fn=collate_padded)

    def val_dataloader(self) -> DataLoader:
        return self._eval_loader(self.data.val)

    def test_dataloader(self) -> list[DataLoader]:
        return [self._eval_loader(items) for items in self.data.tests.values()]

    def transfer_batch_to_device(self, batch: Any, device: torch.device, dataloader_idx: int) -> Any:
        """A ``"frames"`` batch holds video items, which Lightning cannot move (frozen
        dataclasses): it stays on the CPU and the model moves what it reads from them."""
        if self.inputs == "frames":
            return batch
        return super().transfer_batch_to_device(batch, device, dataloader_idx)

    def _eval_loader(self, items: list) -> DataLoader:
        if self.inputs == "frames":
            return DataLoader(items, batch_size=1, collate_fn=collate_items)
        return DataLoader(FeatureDataset(items, False, self.max_seqlen, self.dim), batch_size=1,
                          collate_fn=collate_video)
