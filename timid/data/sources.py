"""Where video items come from, split for training: a generated dataset or the authors' release.

* a generated dataset: the manifest's episodes, one item per (episode, view), features
  under :func:`timid.paths.feature_path`, frame labels under :func:`timid.paths.labels_path`;
  train on the ``sim`` episodes of the ``train`` split, choose the checkpoint on ``val``,
  test ``sim`` and ``shifted`` (zero-shot, the paper's real videos) separately;
* the authors' release (``dataset="release:<benchmark>"``), through :mod:`timid.release`;
  it has no validation split, so one is carved from training (stratified, seeded);
  ``<benchmark>_real`` is the zero-shot test.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from timid import paths, tasksets
from timid.data.items import ManifestVideo, ReleaseItem
from timid.domains import REAL_DOMAIN
from timid.errors import TimidError
from timid.features.cache import check_prompts, load_prompt_features, read_metadata
from timid.features.segments import SEGMENT_LENGTH
from timid.manifest import DOMAINS, load_manifest

RELEASE_PREFIX = "release:"
TASK_SEPARATOR = "/"  # test sets of a several-task run: "<domain>/<task>"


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


def release_benchmark(dataset: str) -> str | None:
    """The benchmark a ``release:<benchmark>`` dataset name names; ``None`` for a generated one."""
    return dataset[len(RELEASE_PREFIX):] if dataset.startswith(RELEASE_PREFIX) else None


def dataset_tasks(dataset: str, root: str | os.PathLike | None = None) -> tuple[str, ...]:
    """The tasks a dataset holds: its manifest's episodes' (a release: its benchmark);
    what the task key ``all`` stands for (:mod:`timid.tasksets`)."""
    benchmark = release_benchmark(dataset)
    if benchmark is not None:
        return (benchmark,)
    return tuple(dict.fromkeys(ep.task for ep in load_manifest(dataset, root).episodes))


def test_sets(dataset: str, tasks: tuple[str, ...], backbone: str | None, by_task: bool,
              root: str | os.PathLike | None = None,
              domains: tuple[str, ...] = DOMAINS) -> dict[str, list]:
    """The test sets of either source: the release's one (``sim``), or a generated dataset's
    per domain (:func:`manifest_tests`, read through ``backbone``'s features)."""
    benchmark = release_benchmark(dataset)
    if benchmark is not None:
        return release_training_data(benchmark, paths.data_root(root)).tests
    if not backbone:
        raise TimidError(f"dataset {dataset!r}: its test videos need a feature backbone, and "
                         "the checkpoint names none")
    return manifest_tests(dataset, tasks, backbone, by_task, root, domains)


def load_training_data(dataset: str, task: str, backbone: str, prompt_encoder: str,
                       root: str | os.PathLike | None = None, seed: int = 0) -> TrainingData:
    """Either source: ``release:<benchmark>`` or a generated dataset's name; ``task`` is a
    task key (:mod:`timid.tasksets`: one task, several, or one held out)."""
    selection = tasksets.resolve(task, None, lambda: dataset_tasks(dataset, root))
    benchmark = release_benchmark(dataset)
    if selection.single is None:
        if benchmark is not None:
            raise TimidError(f"the release {dataset!r} holds one task: train it with --task "
                             f"{benchmark}, not {task!r}")
        return several_tasks_training_data(dataset, selection, backbone, prompt_encoder, root)
    if benchmark is not None:
        if benchmark != task:
            raise TimidError(f"release benchmark {benchmark!r} does not match task {task!r}")
        return release_training_data(benchmark, paths.data_root(root), seed=seed)
    return manifest_training_data(dataset, task, backbone, prompt_encoder, root)
