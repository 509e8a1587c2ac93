"""Generate an arm dataset: ``<data root>/<profile>-arm/`` in the robot data's layout and manifest.

Per episode: one MP4 per view, then the frame labels, then the trace, each
atomic; the trace marks the episode finished, so a rerun skips it. Episodes
of another generation key (config, seed, or the source of this package and of
what it builds on: :func:`source_digest`) stop the run
unless ``force`` regenerates the dataset. The manifest comes last.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict
from pathlib import Path

import numpy as np

from timid import __version__, paths
from timid.executors import Executor
from timid.io import atomic_save_npy, atomic_write_json
from timid.manifest import Episode, Manifest
from timid.profiles import Profile
from timid.sim.arm import episode as arm_episode
from timid.sim.arm.config import check_config, dataset_name
from timid.sim.arm.jobs import TASK, ArmJob, plan_arm_jobs
from timid.sim.config import ArmConfig
from timid.sim.driver import digest_sources, drive, finished_frames, generator_sources
from timid.sim.record import write_video

PACKAGE = Path(__file__).resolve().parent


def source_digest() -> str:
    """A digest of every module of ``timid/sim/arm/`` and of what they build on (the task
    library and the renderer: :func:`~timid.sim.driver.generator_sources`)."""
    return digest_sources(generator_sources() + sorted(PACKAGE.glob("*.py")))


def code_version() -> str:
    return f"{__version__}+arm.{source_digest()}"


def generation_key(config: ArmConfig, seed: int) -> str:
    """Identifies what an episode file was generated from (config, seed, generator source)."""
    text = json.dumps({"arm": asdict(config), "seed": seed, "code": source_digest()}, sort_keys=True, default=list)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def episode_record(job: ArmJob, config: ArmConfig, n_frames: int) -> Episode:
    return Episode(id=job.id, task=TASK, layout=0, domain="sim", label=job.label, split=job.split,
                   n_frames=n_frames, fps=config.fps, views=tuple(config.views), plan=job.index, seed=job.seed)


def run_episode(job: ArmJob, config: ArmConfig, name: str, root: str, key: str) -> Episode:
    """Produce one episode's files (or reuse them when already finished)."""
    done = finished_frames(name, job.id, config.views, root)
    if done is not None:
        return episode_record(job, config, done)
    ex = arm_episode.run(job, config)
    for view, frames in ex.frames.items():
        write_video(paths.video_path(name, job.id, view, root), frames, config.fps)
    atomic_save_npy(paths.labels_path(name, job.id, root), ex.labels)
    d = ex.draw
    atomic_write_json(paths.trace_path(name, job.id, root), {
        "episode": job.id, "generation_key": key, "task": TASK, "label": job.label, "n_frames": len(ex.trace),
        "fps": config.fps, "attempts": ex.attempts, "mistake": job.mistake,
        "injection_s": ex.injection, "placement": asdict(d.placement), "light": list(d.light),
        "ambient": d.ambient, "diffuse": d.diffuse, "speed": d.speed,
        "phases": ex.phases, "propositions": [sorted(frame) for frame in ex.trace],
        "states": np.round(ex.states, 5).tolist(),
    })
    return episode_record(job, config, len(ex.trace))


def generate_arm_dataset(profile: Profile, root=None, seed: int = 0, workers: int | None = None,
                         progress: bool = True, force: bool = False,
                         executor: Executor | None = None) -> Manifest:
    """Generate (or finish) the arm dataset of ``profile`` (its ``arm`` section) on ``executor``
    (default: this machine's pool of ``workers``); returns its manifest."""
    config = profile.arm
    check_config(config)
    key = generation_key(config, seed)
    manifest_config = json.loads(json.dumps({"profile": profile.name, "domain": "arm", "arm": asdict(config),
                                             "generation_key": key}))
    return drive(dataset_name(profile.name), plan_arm_jobs(config, seed), run_episode, config, root=root, key=key,
                 seed=seed, workers=workers or config.workers, code_version=code_version(),
                 manifest_config=manifest_config, progress=progress, force=force, executor=executor)
