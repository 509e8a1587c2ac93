"""Navigation and motion: grid A* paths and a differential-drive controller that never lets robots collide.

Paths come from A* (networkx) on an 8-connected occupancy grid of the
arena: walls and object meshes inflated by the robot radius are blocked, and
a path to one place stays out of the proximity zone of every object that is
not its goal, so a robot is near an object only when its plan sends it there.
A robot going to an object stops on the side it comes from. A pure-pursuit
controller with limited speed, acceleration and turn rate turns the path into
motion. A robot never makes a step that brings it closer than :data:`MIN_GAP` to
another robot, moving or standing; blocked for longer than
:data:`REPLAN_AFTER` seconds it plans a path around its blockers, unless one
of them is a moving robot of higher priority (lower index), which goes first.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cache

import networkx as nx
import numpy as np

from timid.sim import propositions as vocabulary
from timid.sim.layouts import ARENA_HALF, KEEP_OUT_RADIUS, PROXIMITY_RADIUS, ROBOT_RADIUS, Layout, depot_slots
from timid.sim.objects import footprint
from timid.sim.plans import Plan

CELL = 0.08  # grid resolution, metres
MAX_SPEED = 0.45  # m/s
MAX_ACCEL = 0.8  # m/s^2
MAX_TURN = 2.2  # rad/s
LOOKAHEAD = 0.22  # m
CONTROL_HZ = 40  # control steps per second (a whole number per frame, at least one)
MIN_GAP = 2 * ROBOT_RADIUS + 0.02  # centre distance no step may go below
REPLAN_AFTER = 0.8  # seconds blocked before planning around the blockers
ARRIVE_BLOCKED = 0.45  # a decoy counts as reached when blocked this close to it
STOP_GAP = 0.07  # between a robot's edge and an object's mesh when it stops there
APPROACH_SIDES = 16  # directions an object is approached from


def object_reach(label: str) -> float:
    """Distance from an object's centre at which a visiting robot stops (inside the proximity radius)."""
    return float(max(footprint(label))) + ROBOT_RADIUS + STOP_GAP


class Navigator:
    """Collision-free paths between places of one layout."""

    def __init__(self, layout: Layout):
        self.layout = layout
        self.n = int(round(2 * ARENA_HALF / CELL))
        graph = nx.grid_2d_graph(self.n, self.n)
        for i in range(self.n - 1):
            for j in range(self.n - 1):
                graph.add_edge((i, j), (i + 1, j + 1))
                graph.add_edge((i + 1, j), (i, j + 1))
        for u, v in graph.edges:
            graph.edges[u, v]["weight"] = CELL * math.dist(u, v)
        wall = ARENA_HALF - ROBOT_RADIUS - 0.02
        blocked = [node for node in graph if max(map(abs, self.xy(node))) > wall]
        for label, x, y in layout.objects:
            hx, hy = footprint(label)
            for node in graph:
                px, py = self.xy(node)
                gap = math.hypot(max(abs(px - x) - hx, 0.0), max(abs(py - y) - hy, 0.0))
                if gap < ROBOT_RADIUS + 0.03:
                    blocked.append(node)
        graph.remove_nodes_from(blocked)
        self.graph = graph
        self.zones = {label: {node for node in graph if math.dist(self.xy(node), (x, y)) < KEEP_OUT_RADIUS}
                      for label, x, y in layout.objects}

    def xy(self, node: tuple[int, int]) -> tuple[float, float]:
        return (-ARENA_HALF + (node[0] + 0.5) * CELL, -ARENA_HALF + (node[1] + 0.5) * CELL)

    def node(self, xy) -> tuple[int, int]:
        return (int((xy[0] + ARENA_HALF) // CELL), int((xy[1] + ARENA_HALF) // CELL))

    def nearest(self, xy, allowed) -> tuple[int, int]:
        return min(allowed, key=lambda node: math.dist(self.xy(node), xy))

    def goal_point(self, start, place_xy, goal_object: str | None, taken: tuple = ()) -> tuple[float, float]:
        """Where a robot heading for ``place_xy`` stops: the place itself, or for an object the free
        side (not within MIN_GAP of a ``taken`` point) nearest to the side facing ``start``."""
        if goal_object is None:
            return (round(float(place_xy[0]), 3), round(float(place_xy[1]), 3))
        step = 2 * math.pi / APPROACH_SIDES
        facing = round(math.atan2(start[1] - place_xy[1], start[0] - place_xy[0]) / step)
        reach = object_reach(goal_object)
        candidates = [(round(place_xy[0] + reach * math.cos(k * step), 3),
                       round(place_xy[1] + reach * math.sin(k * step), 3))
                      for k in sorted(range(facing - APPROACH_SIDES // 2, facing + APPROACH_SIDES // 2),
                                      key=lambda k: abs(k - facing))]
        candidates = [c for c in candidates if self.node(c) in self.graph]
        for point in candidates:
            if all(math.dist(point, other) >= MIN_GAP + 0.05 for other in taken):
                return point
        return candidates[0]

    def path(self, start, goal, goal_object: str | None, avoid: tuple = ()) -> list[tuple[float, float]] | None:
        """Waypoints from ``start`` to ``goal`` (None when ``avoid``, discs (x, y, r), leave no way)."""
        if not avoid:
            return list(self._cached_path(self.node(start), tuple(goal), goal_object))
        return self._avoiding_path(self.node(start), tuple(goal), goal_object, tuple(avoid))

    @cache  # noqa: B019 - one Navigator per layout, kept for the whole run
    def _forbidden(self, start_node, goal_object):
        inside = {label for label, zone in self.zones.items() if start_node in zone}
        return frozenset().union(*(zone for label, zone in self.zones.items()
                                   if label != goal_object and label not in inside))

    def _avoiding_path(self, start_node, goal, goal_object, avoid):
        forbidden = set(self._forbidden(start_node, goal_object))
        for x, y, r in avoid:
            (i0, j0), (i1, j1) = self.node((x - r, y - r)), self.node((x + r, y + r))
            forbidden |= {(i, j) for i in range(i0, i1 + 1) for j in range(j0, j1 + 1)
                          if math.dist(self.xy((i, j)), (x, y)) < r}
        forbidden.discard(start_node)
        view = nx.subgraph_view(self.graph, filter_node=lambda node: node not in forbidden)
        source = start_node if start_node in view else self.nearest(self.xy(start_node), view.nodes)
        target = self.nearest(goal, view.nodes)
        if math.dist(self.xy(target), goal) > 0.25:
            return None
        try:
            nodes = nx.astar_path(view, source, target, weight="weight",
                                  heuristic=lambda a, b: CELL * math.dist(a, b))
        except nx.NetworkXNoPath:
            return None
        return self._waypoints(nodes, view, goal)

    @cache  # noqa: B019 - one Navigator per layout, kept for the whole run
    def _cached_path(self, start_node, goal, goal_object):
        forbidden = self._forbidden(start_node, goal_object)
        view = nx.subgraph_view(self.graph, filter_node=lambda node: node not in forbidden)
        source = start_node if start_node in view else self.nearest(self.xy(start_node), view.nodes)
        target = self.nearest(goal, view.nodes)
        nodes = nx.astar_path(view, source, target, weight="weight",
                              heuristic=lambda a, b: CELL * math.dist(a, b))
        return tuple(self._waypoints(nodes, view, goal))

    def _waypoints(self, nodes, view, goal) -> list[tuple[float, float]]:
        waypoints = [self.xy(node) for node in self._shortcut(nodes, view)]
        waypoints[-1] = goal
        return waypoints

    def _shortcut(self, nodes, view) -> list:
        """Drop waypoints while the straight segment stays on free cells (string pulling)."""
        kept, i = [nodes[0]], 0
        while i < len(nodes) - 1:
            j = len(nodes) - 1
            while j > i + 1 and not self._visible(nodes[i], nodes[j], view):
                j -= 1
            kept.append(nodes[j])
            i = j
        return kept

    @staticmethod
    def _visible(a, b, view) -> bool:
        steps = int(max(abs(a[0] - b[0]), abs(a[1] - b[1])) * 2) + 1
        return all((math.floor(a[0] + t * (b[0] - a[0]) + 0.5), math.floor(a[1] + t * (b[1] - a[1]) + 0.5)) in view
                   for t in np.linspace(0.0, 1.0, steps + 1))


def _clamp(value: float, low: float, high: float) -> float:
    return min(max(value, low), high)


MOVING = 0.002  # metres per frame: a robot moving less than this stands still


def idle_frames(positions: np.ndarray) -> np.ndarray:
    """Per frame transition (n - 1), True where no robot moves; ``positions`` is (n, robots, >= 2)."""
    step = np.linalg.norm(np.diff(np.asarray(positions)[:, :, :2], axis=0), axis=-1)
    return step.max(axis=1) < MOVING

@dataclass
class _Robot:
    pose: np.ndarray  # x, y, yaw
    home: tuple[float, float]
    actions: tuple
    step: int = 0
    speed: float = 0.0
    path: list | None = None
    place: str = ""  # the place of the current goto
    goal: tuple | None = None
    goal_object: str | None = None
    hold_until: float | None = None
    blocked_for: float = 0.0
    blockers: set = field(default_factory=set)

    @property
    def moving(self) -> bool:
        return self.path is not None


class Execution:
    """Runs a plan in a layout: robot poses at every frame."""

    def __init__(self, layout: Layout, plan: Plan, starts: np.ndarray, navigator: Navigator | None = None):
        self.layout = layout
        self.places = layout.places()
        self.objects = {label for label, _, _ in layout.objects}
        self.navigator = navigator or Navigator(layout)
        homes = depot_slots(layout, len(plan.actions))
        self.robots = [_Robot(pose=np.array(start, dtype=float), home=tuple(home), actions=actions)
                       for start, home, actions in zip(starts, homes, plan.actions)]

    def run(self, n_frames: int, fps: int) -> np.ndarray:
        """Poses (n_frames, n_robots, 3), the first row being the start."""
        substeps = max(1, round(CONTROL_HZ / fps))
        dt = 1.0 / (fps * substeps)
        poses = np.zeros((n_frames, len(self.robots), 3))
        t = 0.0
        for frame in range(n_frames):
            poses[frame] = [r.pose for r in self.robots]
            for _ in range(substeps):
                for index, robot in enumerate(self.robots):
                    self._advance(index, robot, t, dt)
                t += dt
        return poses

    def _advance(self, index: int, robot: _Robot, t: float, dt: float) -> None:
        while robot.step < len(robot.actions) and not robot.moving and robot.hold_until is None:
            action = robot.actions[robot.step]
            if action.kind == "goto":
                place = robot.home if action.place == "home" else self.places[action.place]
                robot.place = action.place
                robot.goal_object = action.place if action.place in self.objects else None
                taken = tuple(tuple(o.goal) for o in self.robots if o is not robot and o.goal is not None
                              and o.goal_object == robot.goal_object)
                robot.goal = self.navigator.goal_point(robot.pose[:2], place, robot.goal_object, taken)
                robot.path = self.navigator.path(robot.pose[:2], robot.goal, robot.goal_object)
            else:
                robot.hold_until = t + action.seconds
        if robot.hold_until is not None:
            if t >= robot.hold_until:
                robot.hold_until = None
                robot.step += 1
            return
        if robot.moving:
            self._drive(index, robot, dt)
            if not robot.path:
                robot.path = None
                robot.speed = 0.0
                robot.step += 1

    def _drive(self, index: int, robot: _Robot, dt: float) -> None:
        x, y, yaw = robot.pose
        path = robot.path
        obstructing = set()
        while len(path) > 1 and math.dist((x, y), path[0]) < LOOKAHEAD:
            obstructing = self._obstructing(index, (x, y), path[1])
            if obstructing:
                break
            path.pop(0)
        if obstructing and math.dist((x, y), path[0]) < 0.05:  # at a waypoint, the way on is taken
            robot.speed = 0.0
            self._blocked(index, robot, obstructing, dt)
            return
        goal_distance = math.dist((x, y), path[-1])
        if len(path) == 1 and goal_distance < 0.03:
            path.clear()
            return
        carrot = path[0]
        error = math.atan2(carrot[1] - y, carrot[0] - x) - yaw
        error = math.atan2(math.sin(error), math.cos(error))
        turn = _clamp(3.0 * error, -MAX_TURN, MAX_TURN)
        wanted = MAX_SPEED * max(0.0, math.cos(error)) ** 3
        wanted = min(wanted, math.sqrt(2 * MAX_ACCEL * goal_distance))
        speed = robot.speed + _clamp(wanted - robot.speed, -MAX_ACCEL * dt, MAX_ACCEL * dt)
        yaw = math.atan2(math.sin(yaw + turn * dt), math.cos(yaw + turn * dt))
        limit = ARENA_HALF - ROBOT_RADIUS - 0.01
        nx_, ny_ = (_clamp(x + speed * math.cos(yaw) * dt, -limit, limit),
                    _clamp(y + speed * math.sin(yaw) * dt, -limit, limit))
        blockers = self._too_close(index, (x, y), (nx_, ny_))
        if blockers:
            nx_, ny_, speed = x, y, 0.0
        robot.speed = speed
        robot.pose[:] = (nx_, ny_, yaw)
        if blockers:
            self._blocked(index, robot, blockers, dt)
        else:
            robot.blocked_for, robot.blockers = 0.0, set()

    def _blocked(self, index: int, robot: _Robot, blockers: set[int], dt: float) -> None:
        robot.blocked_for += dt
        robot.blockers |= blockers
        if robot.blocked_for > REPLAN_AFTER:
            self._unblock(index, robot)

    def _obstructing(self, index: int, a, b) -> set[int]:
        """Robots closer than MIN_GAP to the segment ``a -> b``."""
        (ax, ay), (bx, by) = a, b
        abx, aby = bx - ax, by - ay
        length = abx * abx + aby * aby
        found = set()
        for j, other in enumerate(self.robots):
            if j == index:
                continue
            px, py = other.pose[:2].tolist()
            t = 0.0 if length == 0 else _clamp(((px - ax) * abx + (py - ay) * aby) / length, 0.0, 1.0)
            if math.hypot(ax + t * abx - px, ay + t * aby - py) < MIN_GAP:
                found.add(j)
        return found

    def _too_close(self, index: int, old, new) -> set[int]:
        """Robots that the step ``old -> new`` would bring closer than MIN_GAP."""
        close = set()
        for j, other in enumerate(self.robots):
            if j == index:
                continue
            there = other.pose[:2].tolist()
            before = math.dist(old, there)
            after = math.dist(new, there)
            if after < MIN_GAP and after < before:
                close.add(j)
        return close

    def _unblock(self, index: int, robot: _Robot) -> None:
        """Blocked for a while: call the place reached when it is close, else plan around the blockers."""
        robot.blocked_for = 0.0
        here = robot.pose[:2]
        if robot.goal_object is not None:
            reached = math.dist(here, self.layout.object_xy(robot.goal_object)) < PROXIMITY_RADIUS - 0.05
        else:
            reached = robot.place != "home" and math.dist(here, robot.goal) < ARRIVE_BLOCKED
        if reached:
            robot.path = []
            return
        if any(j < index and self.robots[j].speed > 0.05 for j in robot.blockers):
            robot.blockers = set()  # a moving robot of higher priority goes first
            return
        others = [self.robots[j] for j in robot.blockers]
        avoid = tuple((float(o.pose[0]), float(o.pose[1]), MIN_GAP + 0.05) for o in others)
        if robot.goal_object is not None:  # another side of the object when a blocker stands at this one
            place = self.layout.object_xy(robot.goal_object)
            robot.goal = self.navigator.goal_point(here, place, robot.goal_object,
                                                   tuple((x, y) for x, y, _ in avoid))
        path = self.navigator.path(here, robot.goal, robot.goal_object, avoid)
        if path is not None:
            robot.path = path
        robot.blockers = set()


def propositions(layout: Layout, poses: np.ndarray) -> list[set[str]]:
    """Per frame, the objects that some robot is near (within PROXIMITY_RADIUS), with their
    per-robot and counted forms (:mod:`timid.sim.propositions`)."""
    trace = []
    for frame in poses:
        near = [(label, int(robot)) for label, ox, oy in layout.objects
                for robot in np.flatnonzero(np.hypot(frame[:, 0] - ox, frame[:, 1] - oy) < PROXIMITY_RADIUS)]
        trace.append(vocabulary.frame(near))
    return trace
