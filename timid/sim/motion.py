"""Navigation and motion: grid A* paths and a differential-drive controller.

Paths come from A* (networkx) on an 8-connected occupancy grid of the
arena: walls and objects inflated by the robot radius are blocked, and a path
to one place stays out of the proximity zone of every object that is not its
goal, so a robot is near an object only when its plan sends it there. A
pure-pursuit controller with limited speed, acceleration and turn rate turns
the path into motion; robots yield to moving robots of higher priority (lower
index), which cannot deadlock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import networkx as nx
import numpy as np

from timid.sim.layouts import (ARENA_HALF, KEEP_OUT_RADIUS, OBJECT_RADIUS, PROXIMITY_RADIUS,
                               ROBOT_RADIUS, Layout)
from timid.sim.plans import Plan

CELL = 0.08  # grid resolution, metres
MAX_SPEED = 0.45  # m/s
MAX_ACCEL = 0.8  # m/s^2
MAX_TURN = 2.2  # rad/s
LOOKAHEAD = 0.22  # m
SUBSTEPS = 4  # control steps per frame
SLOT_SPACING = 2 * ROBOT_RADIUS + 0.1


def home_slots(layout: Layout, n_robots: int) -> np.ndarray:
    """Depot slots, rows of up to four robots centred on the depot: (n, 2)."""
    per_row = min(n_robots, 4)
    slots = []
    for i in range(n_robots):
        row, col = divmod(i, per_row)
        slots.append((layout.depot[0] + (col - (per_row - 1) / 2) * SLOT_SPACING,
                      layout.depot[1] + row * SLOT_SPACING))
    return np.array(slots, dtype=float)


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
            reach = OBJECT_RADIUS[label] + ROBOT_RADIUS + 0.04
            blocked += [node for node in graph if math.dist(self.xy(node), (x, y)) < reach]
        graph.remove_nodes_from(blocked)
        self.graph = graph
        self.zones = {label: {node for node in graph if math.dist(self.xy(node), (x, y)) < KEEP_OUT_RADIUS}
                      for label, x, y in layout.objects}

    def xy(self, node: tuple[int, int]) -> tuple[float, float]:
        return (-ARENA_HALF + (node[0] + 0.5) * CELL, -ARENA_HALF + (node[1] + 0.5) * CELL)

    def nearest(self, xy, allowed) -> tuple[int, int]:
        return min(allowed, key=lambda node: math.dist(self.xy(node), xy))

    def path(self, start, goal, goal_object: str | None) -> list[tuple[float, float]]:
        """Waypoints from ``start`` to ``goal`` (to the edge of the object when ``goal_object``)."""
        start_node = (int((start[0] + ARENA_HALF) // CELL), int((start[1] + ARENA_HALF) // CELL))
        return list(self._path(start_node, tuple(np.round(goal, 3)), goal_object))

    @lru_cache(maxsize=None)
    def _path(self, start_node, goal, goal_object):
        inside = {label for label, zone in self.zones.items() if start_node in zone}
        forbidden = set().union(*(zone for label, zone in self.zones.items()
                                  if label != goal_object and label not in inside))
        view = nx.subgraph_view(self.graph, filter_node=lambda node: node not in forbidden)
        source = start_node if start_node in view else self.nearest(self.xy(start_node), view.nodes)
        target = self.nearest(goal, view.nodes)
        nodes = nx.astar_path(view, source, target, weight="weight",
                              heuristic=lambda a, b: CELL * math.dist(a, b))
        waypoints = [self.xy(node) for node in self._shortcut(nodes, view)]
        if goal_object is None:
            waypoints[-1] = goal
        return tuple(waypoints)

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


@dataclass
class _Robot:
    pose: np.ndarray  # x, y, yaw
    home: tuple[float, float]
    actions: tuple
    step: int = 0
    speed: float = 0.0
    path: list | None = None
    hold_until: float | None = None
    done_at: dict | None = None

    @property
    def moving(self) -> bool:
        return self.path is not None


class Execution:
    """Runs a plan in a layout: robot poses and propositions at every frame."""

    def __init__(self, layout: Layout, plan: Plan, starts: np.ndarray, navigator: Navigator | None = None):
        self.layout = layout
        self.places = layout.places()
        self.navigator = navigator or Navigator(layout)
        homes = home_slots(layout, len(plan.actions))
        self.robots = [
            _Robot(pose=np.array(start, dtype=float), home=tuple(home), actions=actions, done_at={})
            for start, home, actions in zip(starts, homes, plan.actions)
        ]

    def run(self, n_frames: int, fps: int) -> np.ndarray:
        """Poses (n_frames, n_robots, 3), the first row being the start."""
        dt = 1.0 / (fps * SUBSTEPS)
        poses = np.zeros((n_frames, len(self.robots), 3))
        t = 0.0
        for frame in range(n_frames):
            poses[frame] = [r.pose for r in self.robots]
            for _ in range(SUBSTEPS):
                for index, robot in enumerate(self.robots):
                    self._advance(index, robot, t, dt)
                t += dt
        return poses

    def _advance(self, index: int, robot: _Robot, t: float, dt: float) -> None:
        while robot.step < len(robot.actions) and not robot.moving and robot.hold_until is None:
            action = robot.actions[robot.step]
            if action.kind == "goto":
                goal = robot.home if action.place == "home" else self.places[action.place]
                target = action.place if action.place in OBJECT_RADIUS else None
                robot.path = self.navigator.path(robot.pose[:2], goal, target)
            elif action.kind == "hold":
                robot.hold_until = t + action.seconds
            elif action.kind == "wait_for":
                other = self.robots[action.robot]
                if action.step not in other.done_at:
                    return
                self._finish(robot, t)
        if robot.hold_until is not None:
            if t >= robot.hold_until:
                robot.hold_until = None
                self._finish(robot, t)
            return
        if robot.moving:
            self._drive(index, robot, dt)
            if not robot.path:
                robot.path = None
                robot.speed = 0.0
                self._finish(robot, t)

    @staticmethod
    def _finish(robot: _Robot, t: float) -> None:
        robot.done_at[robot.step] = t
        robot.step += 1

    def _drive(self, index: int, robot: _Robot, dt: float) -> None:
        x, y, yaw = robot.pose
        path = robot.path
        while len(path) > 1 and math.dist((x, y), path[0]) < LOOKAHEAD:
            path.pop(0)
        goal_distance = math.dist((x, y), path[-1])
        if len(path) == 1 and goal_distance < 0.03:
            path.clear()
            return
        carrot = path[0]
        error = math.atan2(carrot[1] - y, carrot[0] - x) - yaw
        error = math.atan2(math.sin(error), math.cos(error))
        turn = float(np.clip(3.0 * error, -MAX_TURN, MAX_TURN))
        wanted = MAX_SPEED * max(0.0, math.cos(error)) ** 3
        wanted = min(wanted, math.sqrt(2 * MAX_ACCEL * goal_distance))
        if self._blocked(index, robot):
            wanted = 0.0
        robot.speed += float(np.clip(wanted - robot.speed, -MAX_ACCEL * dt, MAX_ACCEL * dt))
        yaw += turn * dt
        robot.pose[:] = (x + robot.speed * math.cos(yaw) * dt, y + robot.speed * math.sin(yaw) * dt,
                         math.atan2(math.sin(yaw), math.cos(yaw)))

    def _blocked(self, index: int, robot: _Robot) -> bool:
        """A moving robot of higher priority is close ahead."""
        x, y, yaw = robot.pose
        for other in self.robots[:index]:
            dx, dy = other.pose[0] - x, other.pose[1] - y
            if other.moving and math.hypot(dx, dy) < 2 * ROBOT_RADIUS + 0.12 \
                    and dx * math.cos(yaw) + dy * math.sin(yaw) > 0:
                return True
        return False


def propositions(layout: Layout, poses: np.ndarray) -> list[set[str]]:
    """Per frame, the objects that some robot is near (within PROXIMITY_RADIUS)."""
    trace = []
    for frame in poses:
        near = set()
        for label, ox, oy in layout.objects:
            if np.any(np.hypot(frame[:, 0] - ox, frame[:, 1] - oy) < PROXIMITY_RADIUS):
                near.add(label)
        trace.append(near)
    return trace
