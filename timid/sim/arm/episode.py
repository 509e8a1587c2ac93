"""One arm episode: draw its scene, execute its script, label it from the physics, render it.

An execution counts only when the physics agrees with the job's class: a
clean job must show no mistake frame, a mistake job at least one. When it
does not (a clean grasp that slipped, a planted miss that grasped anyway),
the job's next attempt draws a new scene, up to :data:`MAX_ATTEMPTS`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from timid.errors import TimidError
from timid.sim.arm.cameras import arm_renderer
from timid.sim.arm.jobs import ArmJob
from timid.sim.arm.labels import GRASP, frame_propositions
from timid.sim.arm.scene import ArmScene, Placement, look
from timid.sim.arm.script import CARRY_INJECTION, Executor, Mistake, script
from timid.sim.config import ArmConfig

MAX_ATTEMPTS = 12
FOOD_AREA = ((-0.05, 0.15), (-0.22, -0.08))  # (x range, y range) on the table
BOWL_AREA = ((-0.05, 0.15), (0.10, 0.22))
CUP_AREA = ((0.17, 0.25), (-0.04, 0.04))


@dataclass(frozen=True)
class Draw:
    """What varies between episodes: placement, light, arm speed and the mistake's time."""

    placement: Placement
    light: tuple[float, float, float]
    ambient: float
    diffuse: float
    speed: float
    mistake: Mistake | None


def _point(area, rng) -> tuple[float, float]:
    return tuple(float(rng.uniform(*bounds)) for bounds in area)


def draw(job: ArmJob, config: ArmConfig, attempt: int) -> Draw:
    rng = np.random.default_rng([job.seed, attempt])
    placement = Placement(food=_point(FOOD_AREA, rng), bowl=_point(BOWL_AREA, rng), cup=_point(CUP_AREA, rng))
    light = (float(rng.uniform(-1, 1)), float(rng.uniform(-1, 1)), 1.0)
    ambient, diffuse = float(rng.uniform(0.45, 0.7)), float(rng.uniform(0.3, 0.6))
    speed = float(rng.uniform(*config.speed))
    at = float(rng.uniform(*CARRY_INJECTION))
    return Draw(placement, light, ambient, diffuse, speed, Mistake(job.mistake, at) if job.mistake else None)


@dataclass
class Execution:
    draw: Draw
    attempts: int
    phases: list[str]
    trace: list[frozenset[str]]
    states: np.ndarray  # (n_frames, 23): see ArmScene.state
    injection: float | None  # seconds
    labels: np.ndarray
    frames: dict[str, list[np.ndarray]]


def _execute(scene: ArmScene, d: Draw, fps: int):
    executor = Executor(scene, script(d.placement.food, d.placement.bowl, d.speed, d.mistake), d.mistake, fps)
    phases, trace, states = [], [], []
    for _ in range(executor.n_frames):
        phase = executor.advance()
        phases.append(phase)
        trace.append(frame_propositions(scene, phase))
        states.append(scene.state())
    return phases, trace, np.stack(states), executor.injection


def run(job: ArmJob, config: ArmConfig) -> Execution:
    """Simulate until the physics agrees with the job's class, then render every view."""
    for attempt in range(MAX_ATTEMPTS):
        d = draw(job, config, attempt)
        with ArmScene(d.placement, look(d.light, d.ambient, d.diffuse)) as scene:
            phases, trace, states, injection = _execute(scene, d, config.fps)
            labels = GRASP.frame_labels(trace)
            if int(labels.any()) != job.label:
                continue
            renderer = arm_renderer(scene, config.image_size)
            frames = {view: [] for view in config.views}
            for state in states:
                scene.set_state(state)
                for view in config.views:
                    frames[view].append(renderer.render(view))
        return Execution(d, attempt + 1, phases, trace, states, injection, labels, frames)
    raise TimidError(f"episode {job.id}: no execution of {MAX_ATTEMPTS} attempts was "
                     f"{'a mistake' if job.label else 'clean'} as planned")
