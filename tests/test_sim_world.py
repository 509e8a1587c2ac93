"""Layouts, plans, navigation and motion of the simulator."""

import itertools
import math

import numpy as np
import pytest

from timid.errors import TimidError
from timid.profiles import PROFILES
from timid.sim import generate as gen
from timid.sim.episodes import plan_jobs
from timid.sim.layouts import (
    ARENA_HALF,
    LAYOUTS,
    MAX_ROBOTS,
    PROXIMITY_RADIUS,
    ROBOT_RADIUS,
    Layout,
    depot_slots,
    get_layouts,
    validate_layout,
)
from timid.sim.motion import MAX_SPEED, Execution, Navigator, idle_frames, propositions
from timid.sim.objects import footprint
from timid.sim.plans import Content, Plan, classify, goto, hold, sample_content, sample_schedule
from timid.sim.record import Renderer
from timid.sim.world import ROBOT_COLOURS, World
from timid.specs import TASKS, Task


def test_shipped_layouts_are_valid_and_distinct():
    assert len(LAYOUTS) == 3
    assert len({layout.objects for layout in LAYOUTS}) == 3
    for layout in LAYOUTS:
        validate_layout(layout)


@pytest.mark.parametrize("objects,match", [
    ((("lion", 1.9, 0.0), ("ball", -0.8, 0.0)), "outside the arena"),
    # the lion's point is inside, but its mesh (about 0.18 x 0.21 m half extents) leaves no passage
    ((("lion", 1.2, 0.0), ("ball", -0.8, 0.0)), "too close to a wall"),
    ((("lion", 0.3, 0.3), ("ball", 0.4, 0.35)), "on top of each other"),
    ((("ball", 0.4, 0.35),), "no lion"),
    ((("lion", 0.3, 0.3), ("ball", -0.8, 0.0), ("cup", 0.0, 0.0)), "unknown object 'cup'"),
])
def test_bad_layouts_are_rejected(objects, match):
    with pytest.raises(TimidError, match=match):
        validate_layout(Layout("bad", objects=objects, depot=(0.0, -1.15), decoys=((1.1, -1.1),)))


def test_depot_slots_on_an_object_or_in_a_wall_are_rejected():
    with pytest.raises(TimidError, match="depot slot .* on top of the lion"):
        validate_layout(Layout("bad", objects=(("lion", 0.0, -0.6), ("ball", 0.0, 0.9)),
                               depot=(0.0, -1.15), decoys=()))
    with pytest.raises(TimidError, match="depot slot 0 .* outside the arena"):
        validate_layout(Layout("bad", objects=(("lion", 0.0, 0.3), ("ball", 0.0, 1.0)),
                               depot=(-1.15, -1.15), decoys=()))


def test_six_depot_slots_fit_every_layout_two_radii_apart():
    for layout in LAYOUTS:
        slots = depot_slots(layout, MAX_ROBOTS)
        assert np.abs(slots).max() <= ARENA_HALF - ROBOT_RADIUS
        gaps = [math.dist(a, b) for a, b in itertools.combinations(slots, 2)]
        assert min(gaps) > 2 * ROBOT_RADIUS


def test_robot_colours_are_distinct_for_every_robot():
    assert len(ROBOT_COLOURS) == MAX_ROBOTS
    rgb = np.array(ROBOT_COLOURS)[:, :3]
    assert min(np.linalg.norm(a - b) for a, b in itertools.combinations(rgb, 2)) > 0.3


def test_lion_mesh_footprint_is_the_teddy_at_scale():
    hx, hy = footprint("lion")
    assert 0.12 < hx < 0.3 and 0.12 < hy < 0.3  # a 5.5x teddy, about 0.4 m across
    assert footprint("ball") == pytest.approx((0.12, 0.12), abs=1e-3)


def test_layout_count_out_of_range():
    with pytest.raises(TimidError, match="between 1 and 3"):
        get_layouts(4)


def test_paths_avoid_other_objects_zones_and_reach_the_goal():
    layout = LAYOUTS[0]
    nav = Navigator(layout)
    lion, ball = layout.object_xy("lion"), layout.object_xy("ball")
    goal = nav.goal_point(layout.depot, lion, "lion")
    path = nav.path(layout.depot, goal, "lion")
    assert math.dist(path[-1], lion) < PROXIMITY_RADIUS
    dense = np.concatenate([np.linspace(a, b, 20) for a, b in zip(path[:-1], path[1:])])
    assert np.hypot(*(dense - ball).T).min() > PROXIMITY_RADIUS


def _plan(*robots):
    return Plan(Content(30.0, ()), tuple(tuple(actions) for actions in robots))


def test_motion_is_smooth_and_speed_limited():
    layout = LAYOUTS[1]
    start = np.c_[depot_slots(layout, 1), [math.pi / 2]]
    fps = 10
    poses = Execution(layout, _plan((hold(0.5), goto("ball"), goto("home"))), start).run(300, fps)
    step = np.hypot(*np.diff(poses[:, 0, :2], axis=0).T)
    assert step.max() <= MAX_SPEED / fps + 1e-6
    trace = propositions(layout, poses)
    assert {"ball", "ball_r0"} in trace and "lion" not in set().union(*trace)  # robot 0 alone
    assert math.dist(poses[-1, 0, :2], start[0, :2]) < 0.06  # back home


def test_robots_drive_around_a_robot_standing_in_their_way():
    layout = LAYOUTS[0]
    slots = depot_slots(layout, 2)
    # robot 1 stands on the straight line from robot 0's slot to decoy 2 (north of the depot)
    starts = np.array([[*slots[0], math.pi / 2], [slots[0][0], slots[0][1] + 0.6, 0.0]])
    plan = _plan((goto("decoy2"), goto("home")), (hold(60.0),))
    poses = Execution(layout, plan, starts).run(400, 10)
    gap = np.hypot(*(poses[:, 0, :2] - poses[:, 1, :2]).T)
    assert gap.min() >= 2 * ROBOT_RADIUS
    assert np.hypot(*(poses[:, 0, :2] - layout.places()["decoy2"]).T).min() < 0.05  # it got there


def test_two_robots_sent_to_the_same_object_stop_at_different_sides():
    layout = LAYOUTS[2]
    starts = np.c_[depot_slots(layout, 2), np.full(2, math.pi / 2)]
    plan = _plan((goto("ball"), hold(20.0)), (goto("ball"), hold(20.0)))
    poses = Execution(layout, plan, starts).run(200, 10)
    ball = layout.object_xy("ball")
    assert all(math.dist(poses[-1, r, :2], ball) < PROXIMITY_RADIUS for r in range(2))
    assert np.hypot(*(poses[:, 0, :2] - poses[:, 1, :2]).T).min() >= 2 * ROBOT_RADIUS


def test_content_keeps_every_robot_busy_and_schedules_reorder_it():
    rng = np.random.default_rng(0)
    content = sample_content(["lion", "ball"], ["decoy0", "decoy1", "decoy2"], 3, 30.0, 4.5, rng)
    places = [v.place for robot in content.visits for v in robot]
    assert {"lion", "ball"} <= set(places)
    for robot in content.visits:  # trips of about 4.5 s plus stays fill most of the 30 s
        assert 30.0 * 0.5 < sum(4.5 + v.seconds for v in robot) + 4.5 < 30.0 * 1.3
    busiest = max(range(3), key=lambda r: len({v.place for v in content.visits[r]}))
    orders = {tuple(a.place for a in sample_schedule(content, rng).actions[busiest] if a.kind == "goto")
              for _ in range(10)}
    assert len(orders) > 1
    for order in orders:  # the same visits every time, then home
        assert sorted(order[:-1]) == sorted(v.place for v in content.visits[busiest]) and order[-1] == "home"


def test_classify_uses_the_formula_on_the_trace():
    ordering = TASKS["ordering"]
    assert classify(ordering, [set(), {"ball"}, set(), {"lion"}], fps=1, objects=["lion", "ball"]) == 0
    late = [set()] + [{"lion"}] * 3 + [{"ball"}]
    assert classify(ordering, late, fps=1, objects=["lion", "ball"]) == 1
    assert classify(ordering, late, fps=10, objects=["lion", "ball"]) is None  # 0.3 s of mistake: too short
    assert classify(ordering, [{"ball"}] * 4, fps=1, objects=["lion", "ball"]) is None  # lion never visited


def test_any_formula_over_lion_and_ball_gets_both_classes_without_a_template():
    response = Task(name="response", formula="G (lion -> F ball)", mistake_formula="lion & !(F ball)",
                    prompt="", mistake_prompt="")
    config = PROFILES["tiny"].dataset
    layout = LAYOUTS[0]
    nav = Navigator(layout)
    rng = np.random.default_rng(1)
    labels = set()
    for _ in range(40):
        content = sample_content(["lion", "ball"], ["decoy0", "decoy1", "decoy2"], 3, 20.0,
                                 gen.trip_seconds(0), rng)
        start = np.c_[depot_slots(layout, 3), np.full(3, math.pi / 2)]
        trace = propositions(layout, Execution(layout, sample_schedule(content, rng), start, nav).run(
            160, config.fps))
        labels.add(classify(response, trace, config.fps, ["lion", "ball"]))
        if {0, 1} <= labels:
            break
    assert {0, 1} <= labels


def test_world_refuses_more_robots_than_colours():
    with pytest.raises(ValueError, match="1 to 6 robots"):
        World(LAYOUTS[0], 7)
    with pytest.raises(ValueError, match="at least one robot"):
        sample_content(["lion"], ["decoy0"], 0, 20.0, 4.0, np.random.default_rng(0))


def test_idle_frames_are_those_where_no_robot_moves():
    positions = np.zeros((4, 2, 2))
    positions[2:, 1, 0] = 0.5  # robot 1 moves between frames 1 and 2 only
    assert idle_frames(positions).tolist() == [True, False, True]


@pytest.mark.parametrize("profile", ["tiny", "default"])
def test_executions_keep_robots_apart_inside_the_arena_and_busy(profile):
    config = PROFILES[profile].dataset
    jobs = [j for j in plan_jobs(config, 11) if j.domain == "sim"][:8]
    lengths = set()
    for job in jobs:
        _, poses, trace, _ = gen.simulate(job, config)
        lengths.add(len(trace))
        for a, b in itertools.combinations(range(config.robots), 2):
            assert np.hypot(*(poses[:, a, :2] - poses[:, b, :2]).T).min() >= 2 * ROBOT_RADIUS, job.id
        assert np.abs(poses[:, :, :2]).max() <= ARENA_HALF - ROBOT_RADIUS
        assert idle_frames(poses).mean() <= gen.MAX_IDLE_SHARE, job.id
    assert len(lengths) >= 3  # episode lengths vary


def test_robots_objects_and_colours_are_visible_from_every_camera():
    with World(LAYOUTS[0], 3) as world:
        world.set_robot_poses(np.array([[-0.4, -0.3, 0.0], [0.0, -0.3, 0.0], [0.4, -0.3, 0.0]]))
        renderer = Renderer(world, 96)
        for view in ("top", "side_a", "side_b", "corner"):
            frame = renderer.render(view).astype(int)
            green = (frame[..., 1] > 150) & (frame[..., 0] < 90) & (frame[..., 2] < 90)
            golden = (frame[..., 0] > 180) & (frame[..., 1] > 90) & (frame[..., 1] < 190) & (frame[..., 2] < 70)
            blue = (frame[..., 2] > 110) & (frame[..., 2] > frame[..., 0] + 50) & (frame[..., 2] > frame[..., 1] + 40)
            assert green.sum() >= 6 and golden.sum() >= 2 and blue.sum() >= 4, \
                (view, green.sum(), golden.sum(), blue.sum())
