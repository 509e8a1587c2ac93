"""Generate a profile's dataset: simulate, label, render and record every episode.

Each episode is written as its videos, then its frame labels, then its
trace, each atomically; the trace comes last and marks the episode finished,
so a rerun (or a run after a kill) skips finished episodes and redoes the rest.
The manifest, with a sha256 per file, is written once every episode is done.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict
from functools import cache, lru_cache

import numpy as np

from timid import __version__, paths
from timid.errors import TimidError
from timid.executors import Executor
from timid.io import atomic_save_npy, atomic_write_json
from timid.manifest import Episode, Manifest
from timid.profiles import Profile
from timid.sim import layouts as layout_facts
from timid.sim import motion
from timid.sim.config import DatasetConfig
from timid.sim.driver import digest_sources, drive, finished_frames, generator_sources
from timid.sim.episodes import EpisodeJob, plan_jobs
from timid.sim.layouts import depot_slots, get_layouts
from timid.sim.plans import (
    can_show,
    classify,
    keeps_its_stays,
    sample_content,
    sample_schedule,
    shows_every_visit,
    watched_per_robot,
)
from timid.sim.record import CLEAN, SHIFTED_SENSOR, SHIFTED_VIEWS, Renderer, write_video
from timid.sim.world import SHIFTED_LOOK, SIM_LOOK, World
from timid.specs import get_task

MAX_CONTENTS = 40  # contents run (that can show the task) for a pair before giving up
MAX_DRAWS = 1000  # contents drawn for a pair, run or not, before giving up (a draw costs ~0.2 ms)
MAX_SCHEDULES = 40  # schedules drawn per content to find a normal and a mistake execution
START_JITTER = 0.03  # metres around each depot slot
MAX_IDLE_SHARE = 0.3  # the most of an execution's frames in which no robot moves
CHUNK = 2  # jobs a worker takes at once: the two episodes of a pair, adjacent in plan_jobs


def source_digest() -> str:
    """A digest of the generator's source (:func:`timid.sim.driver.generator_sources`)."""
    return digest_sources(generator_sources())


def code_version() -> str:
    """The package version plus the digest of the generator's source."""
    return f"{__version__}+sim.{source_digest()}"


def world_facts() -> dict:
    """The simulator constants a dataset depends on (recorded in the manifest)."""
    return {
        "arena_half": layout_facts.ARENA_HALF, "proximity_radius": layout_facts.PROXIMITY_RADIUS,
        "robot_radius": layout_facts.ROBOT_RADIUS, "max_speed": motion.MAX_SPEED,
        "max_turn": motion.MAX_TURN, "layouts": [asdict(layout) for layout in layout_facts.LAYOUTS],
    }


def generation_key(config: DatasetConfig, seed: int) -> str:
    """Identifies what an episode file was generated from (config, seed, world, generator source)."""
    text = json.dumps({"dataset": asdict(config), "seed": seed, "world": world_facts(),
                       "code": source_digest()},
                      sort_keys=True, default=list)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def manifest_config(profile: Profile, seed: int) -> dict:
    """The manifest's ``config``: profile name, dataset section, world constants, generation key."""
    return json.loads(json.dumps(  # JSON types, as a loaded manifest has them
        {"profile": profile.name, "dataset": asdict(profile.dataset), "world": world_facts(),
         "generation_key": generation_key(profile.dataset, seed)}))


def views_of(job: EpisodeJob, config: DatasetConfig) -> tuple[str, ...]:
    return tuple(config.views) if job.domain == "sim" else SHIFTED_VIEWS


@cache
def _navigator(layout_index: int) -> motion.Navigator:
    return motion.Navigator(get_layouts(layout_index + 1)[layout_index])


@cache
def trip_seconds(layout_index: int) -> float:
    """Mean time of one trip between two places of a layout (fitted on long single-robot runs:
    the straight distance at top speed, the detours about cancelling the slow start and stop, plus 0.8 s)."""
    places = list(get_layouts(layout_index + 1)[layout_index].places().values())
    distances = [math.dist(a, b) for a in places for b in places if a != b]
    return float(np.mean(distances)) / motion.MAX_SPEED + 0.8


def _execute(layout, navigator, plan, n_robots, fps, rng):
    """Poses, trace and whether every robot finished its object visits before the episode ended."""
    slots = depot_slots(layout, n_robots)
    starts = np.column_stack([slots + rng.uniform(-START_JITTER, START_JITTER, slots.shape),
                              rng.uniform(np.pi / 3, 2 * np.pi / 3, n_robots)])
    execution = motion.Execution(layout, plan, starts, navigator)
    poses = execution.run(int(round(fps * plan.content.seconds)), fps)
    objects = {label for label, _, _ in layout.objects}
    last_stay = [max((i + 1 for i, a in enumerate(actions) if a.kind == "goto" and a.place in objects), default=-1)
                 for actions in plan.actions]
    complete = all(robot.step > stay for robot, stay in zip(execution.robots, last_stay))
    return poses, motion.propositions(layout, poses), complete


def simulate(job: EpisodeJob, config: DatasetConfig):
    """Execute the job's plan; returns (plan, poses, trace, schedules tried).

    The two jobs of a pair share a seed: both draw the same contents and
    schedules, keep the first content that gave a normal and a mistake
    execution, and each takes the one of its class (the search runs once per
    pair and process: :func:`pair_executions`). An execution counts only
    when every robot finished its object visits within the episode, the trace
    shows each visit apart (:func:`shows_every_visit`), no visit to an object
    watched per robot is stretched by a crowd (:func:`keeps_its_stays`) and no
    robot moves in at most :data:`MAX_IDLE_SHARE` of its frames, so that no
    class is more often cut short, has its visits merged or stretched, and no
    video is mostly a still picture. A content that cannot make every
    proposition of the task true (:func:`can_show`: ``lion2`` needs lion visits
    of two robots) is drawn again without being run and without counting
    against :data:`MAX_CONTENTS`: for exclusive three in four contents give
    only one robot lion visits.
    """
    found, tried = pair_executions(job.task, job.layout, job.seed, config)
    return (*found[job.label], tried)


@lru_cache(maxsize=2)  # the jobs of a pair run one after the other in a worker (CHUNK)
def pair_executions(task_name: str, layout_index: int, seed: int, config: DatasetConfig):
    """The normal (0) and mistake (1) executions of a pair, as (plan, poses, trace), and the
    number of schedules tried to find them (see :func:`simulate`)."""
    task, layout = get_task(task_name), get_layouts(layout_index + 1)[layout_index]
    navigator = _navigator(layout_index)
    objects = [label for label, _, _ in layout.objects]
    decoys = [name for name in layout.places() if name.startswith("decoy")]
    low, high = 1 - config.length_jitter, 1 + config.length_jitter
    per_robot = watched_per_robot(task)
    tried = run = drawn = 0
    while run < MAX_CONTENTS and drawn < MAX_DRAWS:
        rng = np.random.default_rng([seed, drawn])
        drawn += 1
        seconds = config.episode_seconds * rng.uniform(low, high)
        content = sample_content(objects, decoys, config.robots, seconds, trip_seconds(layout_index), rng)
        if not can_show(content, task.propositions):
            continue
        run += 1
        found = {}
        for _ in range(MAX_SCHEDULES):
            plan = sample_schedule(content, rng)
            poses, trace, complete = _execute(layout, navigator, plan, config.robots, config.fps, rng)
            tried += 1
            usable = (complete and shows_every_visit(content, trace, per_robot)
                      and keeps_its_stays(plan, trace, config.fps, per_robot)
                      and motion.idle_frames(poses).mean() <= MAX_IDLE_SHARE)
            label = classify(task, trace, config.fps, objects) if usable else None
            if label is not None and label not in found:
                found[label] = (plan, poses, trace)
                if len(found) == 2:
                    return found, tried
    raise TimidError(f"{task_name} pair of seed {seed} in layout {layout_index}: no plan content "
                     f"gave both a normal and a mistake execution ({run} contents run of {drawn} drawn); "
                     f"episodes of {config.episode_seconds} s may be too short")


def render_views(job: EpisodeJob, config: DatasetConfig, poses: np.ndarray) -> dict[str, list[np.ndarray]]:
    """Frames of every view of the episode."""
    layout = get_layouts(job.layout + 1)[job.layout]
    shifted = job.domain == "shifted"
    sensor = SHIFTED_SENSOR if shifted else CLEAN
    noise = np.random.default_rng([job.seed, job.label, 0x5EED])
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


def run_episode(job: EpisodeJob, config: DatasetConfig, name: str, root: str, key: str) -> Episode:
    """Produce one episode's files (or reuse them when already finished)."""
    done = finished_frames(name, job.id, views_of(job, config), root)
    if done is not None:
        return episode_record(job, config, done)
    plan, poses, trace, schedules = simulate(job, config)
    task = get_task(job.task)
    labels = task.frame_labels(trace, config.fps)
    for view, frames in render_views(job, config, poses).items():
        write_video(paths.video_path(name, job.id, view, root), frames, config.fps)
    atomic_save_npy(paths.labels_path(name, job.id, root), labels)
    record = episode_record(job, config, len(trace))
    atomic_write_json(paths.trace_path(name, job.id, root), {
        "episode": job.id, "generation_key": key, "task": job.task, "label": job.label,
        "n_frames": len(trace), "fps": config.fps, "schedules": schedules,
        "layout": get_layouts(job.layout + 1)[job.layout].name, "plan": plan.to_json(),
        "propositions": [sorted(frame) for frame in trace],
        "positions": np.round(poses, 4).tolist(),
    })
    return record


def generate_dataset(profile: Profile, root=None, seed: int = 0, workers: int | None = None,
                     progress: bool = True, force: bool = False,
                     executor: Executor | None = None) -> Manifest:
    """Generate (or finish) the dataset of ``profile`` under the data root on ``executor``
    (default: this machine's pool of ``workers``); returns its manifest.

    Episodes already made with the same generation key are kept. Episodes made by
    another config, seed or generator code stop the run with an error, or,
    with ``force``, the dataset is removed and generated anew.
    """
    config = profile.dataset
    return drive(profile.name, plan_jobs(config, seed), run_episode, config, root=root,
                 key=generation_key(config, seed), seed=seed, workers=workers or config.workers,
                 code_version=code_version(), manifest_config=manifest_config(profile, seed),
                 progress=progress, force=force, chunk=CHUNK, executor=executor)


def dataset_config_from(data: dict) -> DatasetConfig:
    """A DatasetConfig from its JSON form (lists back to tuples)."""
    try:
        return DatasetConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in data.items()})
    except TypeError as err:
        raise TimidError(f"dataset config: {err}") from None

