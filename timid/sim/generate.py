"""Generate a profile's dataset: simulate, label, render and record every episode.

Each episode is written as its videos, then its frame labels, then its
trace, each atomically; the trace comes last and marks the episode finished,
so a rerun (or a run after a kill) skips finished episodes and redoes the rest.
The manifest, with a sha256 per file, is written once every episode is done.
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing
import tempfile
from dataclasses import asdict
from functools import lru_cache
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from timid import __version__, paths
from timid.errors import TimidError
from timid.io import atomic_save_npy, atomic_write_json, read_json, sha256_file
from timid.manifest import Episode, Manifest, save_manifest
from timid.profiles import DatasetConfig, Profile
from timid.sim import layouts as layout_facts
from timid.sim import motion
from timid.sim.episodes import EpisodeJob, plan_jobs
from timid.sim.layouts import get_layouts
from timid.sim.plans import accept, sample_plan
from timid.sim.record import CLEAN, SHIFTED_SENSOR, SHIFTED_VIEWS, Renderer, write_video
from timid.sim.world import SHIFTED_LOOK, SIM_LOOK, World
from timid.specs import get_task

MAX_ATTEMPTS = 200
START_JITTER = 0.04  # metres around each depot slot
SIM_SOURCES = ("specs.py", "sim/layouts.py", "sim/plans.py", "sim/motion.py", "sim/world.py",
               "sim/record.py", "sim/episodes.py", "sim/generate.py")


def code_version() -> str:
    """The package version plus a digest of the generator's source files."""
    digest = hashlib.sha256()
    for name in SIM_SOURCES:
        digest.update((paths.REPO_ROOT / "timid" / name).read_bytes())
    return f"{__version__}+sim.{digest.hexdigest()[:12]}"


def world_facts() -> dict:
    """The simulator constants a dataset depends on (recorded in the manifest)."""
    return {
        "arena_half": layout_facts.ARENA_HALF, "proximity_radius": layout_facts.PROXIMITY_RADIUS,
        "robot_radius": layout_facts.ROBOT_RADIUS, "max_speed": motion.MAX_SPEED,
        "max_turn": motion.MAX_TURN, "layouts": [asdict(layout) for layout in layout_facts.LAYOUTS],
    }


def recipe_key(config: DatasetConfig, seed: int) -> str:
    """Identifies what an episode file was generated from (config, seed, world)."""
    text = json.dumps({"dataset": asdict(config), "seed": seed, "world": world_facts()},
                      sort_keys=True, default=list)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def recipe_config(profile: Profile, seed: int) -> dict:
    """The manifest's ``config``: profile name, dataset section, world constants, recipe key."""
    return json.loads(json.dumps(  # JSON types, as a loaded manifest has them
        {"profile": profile.name, "dataset": asdict(profile.dataset), "world": world_facts(),
         "recipe": recipe_key(profile.dataset, seed)}))


def views_of(job: EpisodeJob, config: DatasetConfig) -> tuple[str, ...]:
    return tuple(config.views) if job.domain == "sim" else SHIFTED_VIEWS


@lru_cache(maxsize=None)
def _navigator(layout_index: int) -> motion.Navigator:
    return motion.Navigator(get_layouts(layout_index + 1)[layout_index])


def simulate(job: EpisodeJob, config: DatasetConfig):
    """Sample plans until one executes as the job's class; returns (plan, poses, trace, attempts)."""
    task, layout = get_task(job.task), get_layouts(job.layout + 1)[job.layout]
    navigator = _navigator(job.layout)
    decoys = [name for name in layout.places() if name.startswith("decoy")]
    n_frames = int(round(config.fps * config.episode_seconds))
    rng = np.random.default_rng(job.seed)
    reasons = []
    for attempt in range(1, MAX_ATTEMPTS + 1):
        plan = sample_plan(task, job.label, config.robots, decoys, config.episode_seconds, rng)
        slots = motion.home_slots(layout, config.robots)
        starts = np.column_stack([slots + rng.uniform(-START_JITTER, START_JITTER, slots.shape),
                                  rng.uniform(np.pi / 3, 2 * np.pi / 3, config.robots)])
        poses = motion.Execution(layout, plan, starts, navigator).run(n_frames, config.fps)
        trace = motion.propositions(layout, poses)
        kept, reason = accept(task, job.label, trace)
        if kept:
            return plan, poses, trace, attempt
        reasons.append(reason)
    raise TimidError(f"episode {job.id}: no plan executed as class {job.label} in {MAX_ATTEMPTS} "
                     f"attempts (last: {reasons[-1]}); episodes of {config.episode_seconds} s may be "
                     "too short")


def render_views(job: EpisodeJob, config: DatasetConfig, poses: np.ndarray) -> dict[str, list[np.ndarray]]:
    """Frames of every view of the episode."""
    layout = get_layouts(job.layout + 1)[job.layout]
    shifted = job.domain == "shifted"
    sensor = SHIFTED_SENSOR if shifted else CLEAN
    noise = np.random.default_rng(job.seed ^ 0x5EED)
    views = views_of(job, config)
    frames: dict[str, list[np.ndarray]] = {view: [] for view in views}
    with World(layout, config.robots, SHIFTED_LOOK if shifted else SIM_LOOK) as world:
        renderer = Renderer(world, config.image_size)
        for pose in poses:
            world.set_robot_poses(pose)
            for view in views:
                frames[view].append(sensor.apply(renderer.render(view), noise) if shifted
                                    else renderer.render(view))
    return frames


def episode_record(job: EpisodeJob, config: DatasetConfig, n_frames: int) -> Episode:
    return Episode(id=job.id, task=job.task, layout=job.layout, domain=job.domain, label=job.label,
                   split=job.split, n_frames=n_frames, fps=config.fps, views=views_of(job, config),
                   plan=job.plan, seed=job.seed)


def _finished(job: EpisodeJob, config: DatasetConfig, name: str, root, key: str) -> Episode | None:
    trace_file = paths.trace_path(name, job.id, root)
    if not trace_file.exists():
        return None
    trace = read_json(trace_file)
    if trace.get("recipe") != key:
        raise TimidError(f"{trace_file}: generated from another config or seed; remove "
                         f"{paths.dataset_dir(name, root)} or choose another data root")
    files = [paths.labels_path(name, job.id, root)] + [
        paths.video_path(name, job.id, view, root) for view in views_of(job, config)]
    if not all(f.exists() for f in files):
        return None
    return episode_record(job, config, int(trace["n_frames"]))


def run_episode(job: EpisodeJob, config: DatasetConfig, name: str, root: str, key: str) -> Episode:
    """Produce one episode's files (or reuse them when already finished)."""
    done = _finished(job, config, name, root, key)
    if done is not None:
        return done
    plan, poses, trace, attempts = simulate(job, config)
    task = get_task(job.task)
    labels = task.frame_labels(trace)
    for view, frames in render_views(job, config, poses).items():
        write_video(paths.video_path(name, job.id, view, root), frames, config.fps)
    atomic_save_npy(paths.labels_path(name, job.id, root), labels)
    record = episode_record(job, config, len(trace))
    atomic_write_json(paths.trace_path(name, job.id, root), {
        "episode": job.id, "recipe": key, "task": job.task, "label": job.label,
        "n_frames": len(trace), "fps": config.fps, "attempts": attempts,
        "layout": get_layouts(job.layout + 1)[job.layout].name, "plan": plan.to_json(),
        "propositions": [sorted(frame) for frame in trace],
        "positions": np.round(poses, 4).tolist(),
    })
    return record


def _run_packed(packed) -> Episode:
    return run_episode(*packed)


def check_writable(folder: Path) -> None:
    """Fail early, before any work, when ``folder`` cannot be written."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".probe."):
            pass
    except OSError as err:
        raise TimidError(f"{folder}: cannot write the dataset here ({err.strerror or err})") from None


def generate_dataset(profile: Profile, root=None, seed: int = 0, workers: int | None = None,
                     progress: bool = True) -> Manifest:
    """Generate (or finish) the dataset of ``profile`` under the data root; returns its manifest."""
    config = profile.dataset
    jobs = plan_jobs(config, seed)
    root = str(paths.data_root(root))
    name = profile.name
    base = paths.dataset_dir(name, root)
    check_writable(base)
    key = recipe_key(config, seed)
    workers = max(1, int(workers or config.workers or 1))
    packed = [(job, config, name, root, key) for job in jobs]
    bar = tqdm(total=len(jobs), desc=f"dataset {name}", unit="episode", disable=not progress)
    records: list[Episode] = []
    try:
        if workers == 1:
            for item in packed:
                records.append(_run_packed(item))
                bar.update()
        else:
            with multiprocessing.get_context("spawn").Pool(workers) as pool:
                for record in pool.imap_unordered(_run_packed, packed):
                    records.append(record)
                    bar.update()
    finally:
        bar.close()
    order = {job.id: i for i, job in enumerate(jobs)}
    records.sort(key=lambda ep: order[ep.id])
    files = {}
    for ep in records:
        for file in [paths.labels_path(name, ep.id, root), paths.trace_path(name, ep.id, root)] + [
                paths.video_path(name, ep.id, view, root) for view in ep.views]:
            files[file.relative_to(base).as_posix()] = sha256_file(file)
    manifest = Manifest(
        name=name, episodes=records, files=files, seed=seed, code_version=code_version(),
        config=recipe_config(profile, seed),
    )
    save_manifest(manifest, root)
    return manifest


def dataset_config_from(data: dict) -> DatasetConfig:
    """A DatasetConfig from its JSON form (lists back to tuples)."""
    try:
        return DatasetConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in data.items()})
    except TypeError as err:
        raise TimidError(f"dataset config: {err}") from None

