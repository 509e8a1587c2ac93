"""The feature cache: extract every video of a dataset once, and read features back.

Each video's features go to :func:`timid.paths.feature_path` with a JSON of the
same stem beside it: the backbone metadata (what determines the numbers), the
video's fps, frame count, segment count ``T`` and sha256. An entry that passes
:func:`timid.features.format.check_feature_entry` (JSON equal to the request, video
unchanged, a finite float32 array of the size its JSON gives) is skipped; a bad
one (unreadable JSON or array, wrong shape, NaN, another frame count, a changed
video) is extracted again; a sound entry made with other settings is an error
unless ``overwrite`` is set. :func:`read_features`, the one reader of the cache,
reads features back (training, figures). A video that fails
to decode is reported in the summary and nothing is written for it. Extraction
runs through Lightning's ``Trainer.predict``; with ``devices > 1`` each DDP rank
(gloo on CPU) extracts and writes its own shard of the videos. Given an executor
(:mod:`timid.executors`, a Dask cluster say), each video is a job of its own there,
each worker process building the backbone once (:func:`extract_on_worker`).
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterable, Sequence
from functools import lru_cache, partial
from pathlib import Path
from typing import Any

import numpy as np

from timid import paths
from timid.checks import Problem, dataset_manifest, load_npy
from timid.devices import torch_threads
from timid.errors import TimidError
from timid.executors import Executor, chosen
from timid.features.backbones import VideoBackbone, backbone_class, get_backbone
from timid.features.config import FeatureConfig
from timid.features.distributed import run_jobs
from timid.features.format import OtherSettings, check_feature_entry, check_features, load_feature_metadata
from timid.features.prompts import PromptEncoder, encode_prompt_pair, get_prompt_encoder
from timid.features.video import VideoError
from timid.io import atomic_save_npy, atomic_write_json, sha256_file
from timid.manifest import Episode, Manifest, load_manifest
from timid.paths import metadata_path


def backbone_for(config: FeatureConfig, device: str = "cpu") -> VideoBackbone:
    """The backbone a feature config asks for."""
    return get_backbone(config.backbone, config.weights, input_size=config.input_size,
                        frames_per_segment=config.frames_per_segment, crops=config.crops,
                        batch_size=config.batch_size, device=device, precision=config.precision)


def entry_problem(out: Path, request: dict[str, Any], episode: Episode,
                  video_sha256: str | None) -> TimidError | None:
    """Why a video's cache entry cannot be used as it is (None: it can).

    An :class:`~timid.features.format.OtherSettings` for a sound entry made with other
    settings, a :class:`TimidError` naming the file for a missing or bad one.
    """
    try:
        check_feature_entry(out, request, episode.n_frames, video_sha256)
    except TimidError as err:
        return err
    return None


def _plan(manifest: Manifest, request: dict[str, Any], root, overwrite: bool):
    """Jobs to run, keys already extracted, and the bad entries the jobs repair."""
    jobs, skipped, repairs = [], [], []
    for episode in manifest.episodes:
        for view in episode.views:
            video = paths.video_path(manifest.name, episode.id, view, root)
            out = paths.feature_path(manifest.name, request["backbone"], episode.id, view, root)
            key = paths.video_key(episode.id, view)
            digest = sha256_file(video) if video.is_file() else None
            problem = entry_problem(out, request, episode, digest)
            if problem is None:
                skipped.append(key)
                continue
            if isinstance(problem, OtherSettings) and not overwrite:
                raise TimidError(f"{problem}; pass overwrite to replace them")
            if out.is_file() or metadata_path(out).is_file():
                repairs.append(str(problem))
            jobs.append({"key": key, "dataset": manifest.name, "episode": episode.id,
                         "view": view, "video": str(video), "out": str(out),
                         "trace": str(paths.trace_path(manifest.name, episode.id, root)),
                         "fps": episode.fps, "n_frames": episode.n_frames,
                         "video_sha256": digest})
    return jobs, skipped, repairs


def extract_video_job(backbone: VideoBackbone, job: dict[str, Any]) -> dict[str, Any]:
    """Extract one video and write its array and JSON; a bad video gives a failure record."""
    start = time.perf_counter()
    record = {"video": job["key"], "path": job["video"]}
    try:
        reader = backbone.job_reader(job)
        features = backbone.extract_video_from(reader)
        if reader.n_frames != job["n_frames"]:
            raise VideoError(f"{job['video']}: decoded {reader.n_frames} frames, the manifest "
                             f"says {job['n_frames']} (truncated or replaced video?)")
    except (TimidError, FileNotFoundError) as err:
        return record | {"status": "failed", "error": str(err)}
    n_segments = int(features.shape[-2])
    atomic_save_npy(job["out"], features.astype(np.float32))
    atomic_write_json(metadata_path(Path(job["out"])), backbone.metadata() | {
        "dataset": job["dataset"], "episode": job["episode"], "view": job["view"],
        "fps": job["fps"], "n_frames": reader.n_frames, "T": n_segments,
        "video_sha256": job["video_sha256"],
    })
    return record | {"status": "extracted", "seconds": time.perf_counter() - start,
                     "video_frames": reader.n_frames,
                     "backbone_frames": n_segments * backbone.frames_per_segment * backbone.crops}


@lru_cache(maxsize=1)
def _worker_backbone(config: FeatureConfig) -> VideoBackbone:
    return backbone_for(config)


def extract_on_worker(config: FeatureConfig, job: dict[str, Any]) -> dict[str, Any]:
    """:func:`extract_video_job` on an executor's worker, which builds the backbone of
    ``config`` once and keeps it for the worker's next job of the same config."""
    return extract_video_job(_worker_backbone(config), job)


def _run_on(executor: Executor, config: FeatureConfig, jobs: list[dict[str, Any]],
            progress: bool) -> list[dict[str, Any]]:
    from tqdm.auto import tqdm

    calls = [(config, job) for job in jobs]
    return [record for _, record in tqdm(executor.run(extract_on_worker, calls), total=len(jobs),
                                          desc="videos", unit="video", disable=not progress)]


def extract_dataset(dataset: str, config: FeatureConfig, root=None, devices: int = 1,
                    progress: bool = True, *, overwrite: bool = False, accelerator: str = "cpu",
                    threads: int | None = None, executor: Executor | None = None) -> dict[str, Any]:
    """Extract the features of every video of ``dataset``; returns a summary of the run.

    The videos run through Lightning on ``devices`` of this machine, or as the jobs of
    ``executor`` or of the Dask scheduler of ``$TIMID_SCHEDULER`` (``devices``,
    ``accelerator`` and ``threads`` are then the workers' own)."""
    if devices < 1:
        raise ValueError(f"devices must be >= 1, got {devices}")
    config = backbone_class(config.backbone).fitted_config(
        dataset, config, root, devices=devices, progress=progress, overwrite=overwrite,
        accelerator=accelerator, threads=threads, executor=executor)
    manifest = load_manifest(dataset, root)
    paths.check_inside(paths.dataset_features_dir(dataset, root),
                       paths.features_dir(dataset, config.backbone, root),
                       paths.prompts_dir(dataset, config.prompt_encoder, root))
    threads = threads or max(1, (os.cpu_count() or 1) // devices)
    with torch_threads(threads):  # for this extraction only: the caller's count is restored
        request = backbone_for(config).metadata()
        jobs, skipped, repairs = _plan(manifest, request, root, overwrite)
        start = time.perf_counter()
        records = []
        if jobs:
            with chosen(executor) as on:
                records = _run_on(on, config, jobs, progress) if on is not None else run_jobs(
                    extract_video_job, partial(backbone_for, config), jobs,
                    paths.features_dir(dataset, config.backbone, root), devices=min(devices, len(jobs)),
                    accelerator=accelerator, progress=progress, threads=threads)
        seconds = time.perf_counter() - start
    done = [r for r in records if r["status"] == "extracted"]
    video_frames = sum(r["video_frames"] for r in done)
    return {
        "dataset": dataset, "backbone": config.backbone, "metadata": request,
        "videos": len(jobs) + len(skipped), "extracted": sorted(r["video"] for r in done),
        "skipped": sorted(skipped), "repaired": repairs,
        "failed": sorted(({"video": r["video"], "path": r["path"], "error": r["error"]}
                          for r in records if r["status"] == "failed"), key=lambda r: r["video"]),
        "seconds": seconds, "video_seconds": sum(r["seconds"] for r in done),
        "video_frames": video_frames,
        "backbone_frames": sum(r["backbone_frames"] for r in done),
        "video_frames_per_second": video_frames / seconds if seconds > 0 and done else 0.0,
    }


def read_metadata(array_path: Path) -> dict[str, Any]:
    """The JSON the cache wrote beside a feature array; empty when there is none."""
    meta_file = metadata_path(array_path)
    return load_feature_metadata(meta_file) if meta_file.is_file() else {}


def read_features(path: Path, backbone: str | None = None) -> np.ndarray:
    """The one reader of cached features: ``(C, T, D)`` float32, checked against its JSON.

    The array must be finite and, when its JSON is there, pass
    :func:`timid.features.format.check_feature_entry` and be of ``backbone`` if given.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no features; run timid extract first")
    meta = read_metadata(path)
    if not meta:
        return check_features(load_npy(path), path)
    if backbone is not None and meta["backbone"] != backbone:
        raise TimidError(f"{metadata_path(path)}: features of backbone {meta['backbone']!r}, "
                         f"not {backbone!r}")
    return check_feature_entry(path)


def write_prompt_features(path: Path, encoder: PromptEncoder, prompt: str,
                          mistake_prompt: str) -> np.ndarray:
    """Encode a (task, mistake) prompt pair and write it with a JSON of the texts."""
    pair = encode_prompt_pair(encoder, prompt, mistake_prompt)
    atomic_save_npy(path, pair)
    atomic_write_json(metadata_path(path), encoder.metadata() | {
        "prompt": prompt, "mistake_prompt": mistake_prompt})
    return pair


def extract_prompts(dataset: str, encoder_name: str, tasks: Iterable[str], root=None,
                    weights: str | None = None) -> dict[str, Path]:
    """Write ``(2, D_text)`` prompt features of each task (prompts from :mod:`timid.specs`)."""
    from timid.specs import get_task

    encoder = get_prompt_encoder(encoder_name, weights)
    written = {}
    for name in tasks:
        task = get_task(name)
        path = paths.prompt_feature_path(dataset, encoder_name, name, root)
        write_prompt_features(path, encoder, task.prompt, task.mistake_prompt)
        written[name] = path
    return written


def extract_features(dataset: str, config: FeatureConfig, root=None, *, strict: bool = False,
                     prompt_weights: str | None = None, **options: Any) -> dict[str, Any]:
    """What ``timid extract`` does: the video features of ``dataset`` (:func:`extract_dataset`,
    ``options`` go there) and the prompt features of its tasks (under the summary's
    ``prompts``). With ``strict`` a video that could not be read is an error naming it."""
    summary = extract_dataset(dataset, config, root=root, **options)
    if strict and summary["failed"]:
        raise TimidError(f"{dataset}: {len(summary['failed'])} video(s) could not be read: "
                         + "; ".join(failure["error"] for failure in summary["failed"]))
    tasks = sorted({ep.task for ep in load_manifest(dataset, root).episodes})
    summary["prompts"] = extract_prompts(dataset, config.prompt_encoder, tasks, root=root,
                                         weights=prompt_weights)
    return summary


def check_prompts(array: np.ndarray, source: str) -> np.ndarray:
    """A finite ``(2, D_text)`` float32 prompt pair; else a clear error."""
    array = np.asarray(array, dtype=np.float32)
    if array.ndim != 2 or array.shape[0] != 2:
        raise TimidError(f"{source}: prompt features must be (2, D_text), got {array.shape}")
    if not np.isfinite(array).all():
        raise TimidError(f"{source}: prompt features contain NaN or infinite values")
    return array


def load_prompt_features(dataset: str, encoder: str, task: str, root=None) -> np.ndarray:
    """Cached ``(2, D_text)`` finite prompt features of a task."""
    path = paths.prompt_feature_path(dataset, encoder, task, root)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no prompt features; run `timid extract --dataset "
                                f"{dataset} --prompt-encoder {encoder}`")
    array = check_features(load_npy(path), path)[0]
    if array.shape[0] != 2:
        raise TimidError(f"{path}: expected a (2, D) array, got {array.shape}")
    return array


def verify_features(dataset: str, config: FeatureConfig, root=None) -> list[Problem]:
    """Every bad file of a dataset's feature cache against its manifest and ``config``.

    Video features must exist, match the requested backbone settings, the
    manifest's frame count and the current video, and hold finite float32 arrays
    of the size their JSON gives; prompt features of each task must be ``(2, D)``.
    """
    manifest = dataset_manifest(dataset, root)
    fitted = backbone_class(config.backbone).fitted_config(dataset, config, root, fit=False)
    request = backbone_for(fitted).metadata()
    problems = []
    for episode in manifest.episodes:
        for view in episode.views:
            video = paths.video_path(dataset, episode.id, view, root)
            out = paths.feature_path(dataset, config.backbone, episode.id, view, root)
            digest = sha256_file(video) if video.is_file() else None
            problem = entry_problem(out, request, episode, digest)
            if problem is not None:
                problems.append(Problem(getattr(problem, "path", out), str(problem), episode.id))
    for task in sorted({episode.task for episode in manifest.episodes}):
        try:
            load_prompt_features(dataset, config.prompt_encoder, task, root)
        except (TimidError, FileNotFoundError) as err:
            path = paths.prompt_feature_path(dataset, config.prompt_encoder, task, root)
            problems.append(Problem(path, str(err)))
    return problems


def summary_lines(summary: dict[str, Any]) -> Sequence[str]:
    """A short human-readable account of an extraction run."""
    lines = [f"{summary['dataset']} / {summary['backbone']}: {len(summary['extracted'])} "
             f"extracted, {len(summary['skipped'])} already there, "
             f"{len(summary['failed'])} failed of {summary['videos']} videos "
             f"(D={summary['metadata']['dim']}, {summary['seconds']:.1f} s, "
             f"{summary['video_frames_per_second']:.0f} video frames/s)"]
    lines += [f"  redone: {problem}" for problem in summary["repaired"]]
    lines += [f"  failed: {f['error']}" for f in summary["failed"]]
    return lines
