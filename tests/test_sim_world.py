"""Layouts, plans, navigation and motion of the simulator."""

import math

import numpy as np
import pytest

from timid.errors import TimidError
from timid.sim.layouts import LAYOUTS, PROXIMITY_RADIUS, Layout, get_layouts, validate_layout
from timid.sim.motion import MAX_SPEED, Execution, Navigator, home_slots, propositions
from timid.sim.plans import Plan, accept, goto, hold, sample_plan
from timid.sim.record import Renderer
from timid.sim.world import World
from timid.specs import TASKS


def test_shipped_layouts_are_valid_and_distinct():
    assert len(LAYOUTS) == 3
    assert len({layout.objects for layout in LAYOUTS}) == 3
    for layout in LAYOUTS:
        validate_layout(layout)


@pytest.mark.parametrize("objects,match", [
    ((("lion", 1.9, 0.0), ("ball", -0.8, 0.0)), "outside the arena"),
    ((("lion", 0.3, 0.3), ("ball", 0.4, 0.35)), "on top of each other"),
])
def test_bad_layouts_are_rejected(objects, match):
    with pytest.raises(TimidError, match=match):
        validate_layout(Layout("bad", objects=objects, depot=(0.0, -1.2), decoys=((1.1, -1.1),)))


def test_depot_on_an_object_is_rejected():
    with pytest.raises(TimidError, match="depot .* on top of the lion"):
        validate_layout(Layout("bad", objects=(("lion", 0.0, -1.0), ("ball", 0.0, 0.8)),
                               depot=(0.0, -1.1), decoys=()))


def test_layout_count_out_of_range():
    with pytest.raises(TimidError, match="between 1 and 3"):
        get_layouts(4)


def test_paths_avoid_other_objects_zones_and_reach_the_goal():
    layout = LAYOUTS[0]
    nav = Navigator(layout)
    path = nav.path(layout.depot, layout.object_xy("lion"), "lion")
    lion, ball = layout.object_xy("lion"), layout.object_xy("ball")
    assert math.dist(path[-1], lion) < PROXIMITY_RADIUS
    dense = np.concatenate([np.linspace(a, b, 20) for a, b in zip(path[:-1], path[1:])])
    assert np.hypot(*(dense - ball).T).min() > PROXIMITY_RADIUS


def test_motion_is_smooth_and_speed_limited():
    layout = LAYOUTS[1]
    plan = Plan("mutex", 0, actions=((hold(0.5), goto("ball"), goto("home")),), roles=(("ball", 0),))
    start = np.c_[home_slots(layout, 1), [math.pi / 2]]
    fps = 10
    poses = Execution(layout, plan, start).run(300, fps)
    step = np.hypot(*np.diff(poses[:, 0, :2], axis=0).T)
    assert step.max() <= MAX_SPEED / fps + 1e-6
    trace = propositions(layout, poses)
    assert {"ball"} in trace and "lion" not in set().union(*trace)
    assert math.dist(poses[-1, 0, :2], start[0, :2]) < 0.06  # back home


@pytest.mark.parametrize("task", ["mutex", "ordering"])
@pytest.mark.parametrize("label", [0, 1])
def test_sampled_plans_execute_as_their_class_most_of_the_time(task, label):
    layout = LAYOUTS[0]
    nav = Navigator(layout)
    decoys = [k for k in layout.places() if k.startswith("decoy")]
    kept, roles = 0, set()
    for seed in range(8):
        rng = np.random.default_rng(seed)
        plan = sample_plan(TASKS[task], label, 3, decoys, 20.0, rng)
        roles.add(plan.roles)
        start = np.c_[home_slots(layout, 3), np.full(3, math.pi / 2)]
        trace = propositions(layout, Execution(layout, plan, start, nav).run(200, 10))
        kept += accept(TASKS[task], label, trace)[0]
    assert kept >= 4
    assert len(roles) > 1  # roles change between plans


def test_accept_rejects_the_wrong_class():
    normal = [set(), {"ball"}, set(), {"lion"}]
    assert accept(TASKS["ordering"], 0, normal)[0]
    ok, why = accept(TASKS["ordering"], 1, normal)
    assert not ok and "normal" in why


def test_zero_robots_is_an_error():
    with pytest.raises(ValueError, match="at least one robot"):
        World(LAYOUTS[0], 0)
    with pytest.raises(ValueError, match="at least one robot"):
        sample_plan(TASKS["mutex"], 0, 0, ["decoy0"], 20.0, np.random.default_rng(0))


def test_robots_objects_and_colours_are_visible_from_every_camera():
    with World(LAYOUTS[0], 3) as world:
        world.set_robot_poses(np.array([[-0.4, -0.3, 0.0], [0.0, -0.3, 0.0], [0.4, -0.3, 0.0]]))
        renderer = Renderer(world, 96)
        for view in ("top", "side_a", "side_b", "corner"):
            frame = renderer.render(view).astype(int)
            green = (frame[..., 1] > 150) & (frame[..., 0] < 90) & (frame[..., 2] < 90)
            golden = (frame[..., 0] > 180) & (frame[..., 1] > 90) & (frame[..., 1] < 190) & (frame[..., 2] < 70)
            blue = (frame[..., 2] > 110) & (frame[..., 2] > frame[..., 0] + 50) & (frame[..., 2] > frame[..., 1] + 40)
            assert green.sum() >= 6 and golden.sum() >= 2 and blue.sum() >= 4, (view, green.sum(), golden.sum(), blue.sum())
