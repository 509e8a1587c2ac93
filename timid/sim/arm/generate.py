"""Generate an arm dataset: ``<data root>/<profile>-arm/`` in the robot data's layout and manifest.

Per episode: one MP4 per view, then the frame labels, then the trace, each
atomic; the trace marks the episode finished, so a rerun skips it. Episodes
made by another recipe (config, seed or this package's source) stop the run
unless ``force`` regenerates the dataset. The manifest comes last.
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing
import shutil
from dataclasses import asdict
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from timid import __version__, paths
from timid.errors import TimidError
from timid.io import atomic_save_npy, atomic_write_json, read_json, sha256_file
from timid.manifest import Episode, Manifest, save_manifest
from timid.sim.arm import episode as arm_episode
from timid.sim.arm.config import ArmConfig, check_config, dataset_name, get_arm_config
from timid.sim.arm.jobs import TASK, ArmJob, plan_arm_jobs
from timid.sim.generate import DATA_PARTS, _terminate_on_sigterm, _worker_init, check_writable, stale_episodes
from timid.sim.record import write_video

PACKAGE = Path(__file__).resolve().parent


def source_digest() -> str:
    """A digest of every module of ``timid/sim/arm/`` (the robot generator's digest does not cover them)."""
    digest = hashlib.sha256()
    for file in sorted(PACKAGE.glob("*.py")):
        digest.update(file.relative_to(paths.REPO_ROOT).as_posix().encode() + b"\0" + file.read_bytes())
    return digest.hexdigest()[:12]


def code_version() -> str:
    return f"{__version__}+arm.{source_digest()}"


def recipe_key(config: ArmConfig, seed: int) -> str:
    """Identifies what an episode file was generated from (config, seed, generator source)."""
    text = json.dumps({"arm": asdict(config), "seed": seed, "code": source_digest()}, sort_keys=True, default=list)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def episode_record(job: ArmJob, config: ArmConfig, n_frames: int) -> Episode:
    return Episode(id=job.id, task=TASK, layout=0, domain="sim", label=job.label, split=job.split,
                   n_frames=n_frames, fps=config.fps, views=tuple(config.views), plan=job.index, seed=job.seed)


def _finished(job: ArmJob, config: ArmConfig, name: str, root) -> Episode | None:
    trace = paths.trace_path(name, job.id, root)
    files = [trace, paths.labels_path(name, job.id, root)] + [
        paths.video_path(name, job.id, view, root) for view in config.views]
    if not all(f.exists() for f in files):
        return None
    return episode_record(job, config, int(read_json(trace)["n_frames"]))


def run_episode(job: ArmJob, config: ArmConfig, name: str, root: str, key: str) -> Episode:
    """Produce one episode's files (or reuse them when already finished)."""
    done = _finished(job, config, name, root)
    if done is not None:
        return done
    ex = arm_episode.run(job, config)
    for view, frames in ex.frames.items():
        write_video(paths.video_path(name, job.id, view, root), frames, config.fps)
    atomic_save_npy(paths.labels_path(name, job.id, root), ex.labels)
    d = ex.draw
    atomic_write_json(paths.trace_path(name, job.id, root), {
        "episode": job.id, "recipe": key, "task": TASK, "label": job.label, "n_frames": len(ex.trace),
        "fps": config.fps, "attempts": ex.attempts, "mistake": job.mistake,
        "injection_s": ex.injection, "placement": asdict(d.placement), "light": list(d.light),
        "ambient": d.ambient, "diffuse": d.diffuse, "speed": d.speed,
        "phases": ex.phases, "propositions": [sorted(frame) for frame in ex.trace],
        "states": np.round(ex.states, 5).tolist(),
    })
    return episode_record(job, config, len(ex.trace))


def _run_packed(packed) -> Episode:
    return run_episode(*packed)


def generate_arm_dataset(profile: str, root=None, seed: int = 0, workers: int | None = None,
                         progress: bool = True, force: bool = False, config: ArmConfig | None = None) -> Manifest:
    """Generate (or finish) the arm dataset of ``profile``; ``config`` replaces the profile's."""
    config = config or get_arm_config(profile)
    check_config(config)
    jobs = plan_arm_jobs(config, seed)
    root = str(paths.data_root(root))
    name = dataset_name(profile)
    base = paths.dataset_dir(name, root)
    key = recipe_key(config, seed)
    stale = stale_episodes(name, root, key)
    if stale and not force:
        raise TimidError(f"{base}: {len(stale)} episodes (e.g. {stale[0]}) were made by another config, seed "
                         "or generator code; rerun with --force to regenerate the dataset, or choose "
                         "another data root")
    if stale:
        for part in DATA_PARTS:
            shutil.rmtree(base / part, ignore_errors=True)
        paths.manifest_path(name, root).unlink(missing_ok=True)
    check_writable(base)
    workers = max(1, int(workers or config.workers))
    packed = [(job, config, name, root, key) for job in jobs]
    records: list[Episode] = []
    with tqdm(total=len(jobs), desc=f"dataset {name}", unit="episode", disable=not progress) as bar, \
            _terminate_on_sigterm():
        if workers == 1:
            for item in packed:
                records.append(_run_packed(item))
                bar.update()
        else:
            with multiprocessing.get_context("spawn").Pool(workers, initializer=_worker_init) as pool:
                for record in pool.imap_unordered(_run_packed, packed):
                    records.append(record)
                    bar.update()
                pool.close()
                pool.join()
    order = {job.id: i for i, job in enumerate(jobs)}
    records.sort(key=lambda ep: order[ep.id])
    files = {}
    for ep in records:
        for file in [paths.labels_path(name, ep.id, root), paths.trace_path(name, ep.id, root)] + [
                paths.video_path(name, ep.id, view, root) for view in ep.views]:
            files[file.relative_to(base).as_posix()] = sha256_file(file)
    config_json = json.loads(json.dumps({"profile": profile, "domain": "arm", "arm": asdict(config),
                                         "recipe": key}))
    manifest = Manifest(name=name, episodes=records, files=files, seed=seed, code_version=code_version(),
                        config=config_json)
    save_manifest(manifest, root)
    return manifest
