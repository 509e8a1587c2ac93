"""Speed target: PyBullet's CPU renderer gives >= 60 frames/s at 224x224 on one core."""

import time

import numpy as np
import pytest

from timid.sim.layouts import LAYOUTS
from timid.sim.motion import home_slots
from timid.sim.record import SIM_VIEWS, Renderer
from timid.sim.world import World


@pytest.mark.benchmark
def test_render_at_least_60_frames_per_second_at_224():
    with World(LAYOUTS[0], 3) as world:
        renderer = Renderer(world, 224)
        poses = np.c_[home_slots(LAYOUTS[0], 3), np.zeros(3)]
        for view in SIM_VIEWS:
            renderer.render(view)
        frames, start = 0, time.perf_counter()
        for step in range(60):
            poses[:, 1] += 0.02
            world.set_robot_poses(poses)
            for view in SIM_VIEWS:
                renderer.render(view)
                frames += 1
        rate = frames / (time.perf_counter() - start)
    print(f"render: {rate:.0f} frames/s at 224x224 (one core)")
    assert rate >= 60
