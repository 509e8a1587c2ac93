"""What an episode's files are made of agrees with its own world: the trace holds, frame by frame,
the objects a robot is near in the same frame's poses; the frames are drawn from the episode's
own layout; the shifted domain's frames carry its sensor's colour cast (each checked against a
few lines computed or rendered here)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from timid.profiles import PROFILES
from timid.sim import generate as gen
from timid.sim.episodes import EpisodeJob, plan_jobs
from timid.sim.layouts import LAYOUTS, PROXIMITY_RADIUS
from timid.sim.record import Renderer
from timid.sim.world import SHIFTED_LOOK, SIM_LOOK, World

CONFIG = replace(PROFILES["default"].dataset, image_size=64)
AWAY = np.c_[np.full((CONFIG.robots, 2), 5.0), np.zeros(CONFIG.robots)][None]  # one frame, robots out of sight


def job(layout: int, domain: str) -> EpisodeJob:
    return EpisodeJob(id="e", task="mutex", layout=layout, domain=domain, label=0, split="test",
                      plan=0, seed=1)


def plain_render(layout: int, look, view: str) -> np.ndarray:
    """The frame of ``view`` with the robots out of sight, rendered here without any sensor."""
    with World(LAYOUTS[layout], CONFIG.robots, look) as world:
        world.set_robot_poses(AWAY[0])
        return Renderer(world, CONFIG.image_size).render(view)


def test_trace_holds_the_objects_near_a_robot_in_the_same_frame():
    config = PROFILES["tiny"].dataset
    episode = next(j for j in plan_jobs(config, 5) if j.label == 1)
    _, poses, trace, _ = gen.simulate(episode, config)
    layout = LAYOUTS[episode.layout]
    assert len(trace) == len(poses)
    for frame, (pose, near) in enumerate(zip(poses, trace)):
        expected = set()
        for label, x, y in layout.objects:  # some robot, each robot, two or more robots
            robots = np.flatnonzero(np.hypot(pose[:, 0] - x, pose[:, 1] - y) < PROXIMITY_RADIUS)
            expected |= ({label} | {f"{label}_r{r}" for r in robots}) if len(robots) else set()
            expected |= {f"{label}2"} if len(robots) >= 2 else set()
        assert near == expected, frame
    assert len({frozenset(near) for near in trace}) > 2  # robots come and go


@pytest.mark.parametrize("layout", sorted({1, CONFIG.layouts - 1}))
def test_frames_are_drawn_from_the_episodes_own_layout(layout):
    frames = gen.render_views(job(layout, "sim"), CONFIG, AWAY)
    assert set(frames) == set(CONFIG.views)
    for view, (frame,) in frames.items():
        np.testing.assert_array_equal(frame, plain_render(layout, SIM_LOOK, view))
        assert np.abs(frame.astype(int) - plain_render(0, SIM_LOOK, view)).mean() > 1, view


def test_shifted_frames_carry_the_sensors_colour_cast_and_noise():
    (view, (frame,)), = gen.render_views(job(1, "shifted"), CONFIG, AWAY).items()
    clean = plain_render(1, SHIFTED_LOOK, view).astype(float)
    ratio = frame.astype(float).mean((0, 1)) / clean.mean((0, 1))
    # the sensor's white balance (1.06, 1.0, 0.9): blue down by a tenth, green as it was
    assert 0.86 < ratio[2] < 0.94 and abs(ratio[1] - 1) < 0.03, ratio
    gain = np.clip(clean * [1.06, 1.0, 0.9], 0, 255)
    assert np.abs(frame - gain).mean() > 1  # blur, noise and JPEG on top of the cast
