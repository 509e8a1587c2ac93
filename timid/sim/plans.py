"""Multi-robot action plans with roles, decoys and synchronisation.

A plan gives each robot a sequence of actions: ``goto`` a named place of the
layout (``lion``, ``ball``, ``decoyK``, or ``home``: its own depot slot),
``hold`` still for some seconds, or ``wait_for`` another robot to finish one
of its actions (the synchronisation a Petri-net plan generator would give).
Roles change between plans: which robot visits which object is drawn anew,
and the robots the task does not need run decoy trips.

A sampled plan is only a *candidate*: :func:`timid.sim.generate` executes it
and keeps it as normal only if the executed trace satisfies the task formula,
as mistake only if it violates it (see :func:`accept`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from timid.specs import Task

MISTAKE_FRACTION = (0.12, 0.45)  # accepted share of frames showing the mistake
_MISTAKE_HOLD = (0.10, 0.30)  # share of the episode a mistake is held for, before approach and departure


@dataclass(frozen=True)
class Action:
    kind: str  # "goto", "hold" or "wait_for"
    place: str = ""  # goto: a place of the layout or "home"
    seconds: float = 0.0  # hold: duration
    robot: int = -1  # wait_for: the robot ...
    step: int = -1  # ... and the index of its action to be finished

    def __post_init__(self) -> None:
        if self.kind not in ("goto", "hold", "wait_for"):
            raise ValueError(f"unknown action kind {self.kind!r}")


@dataclass(frozen=True)
class Plan:
    """Actions per robot, plus the roles for the record."""

    task: str
    label: int  # the class the plan aims at (1: mistake)
    actions: tuple[tuple[Action, ...], ...]
    roles: tuple[tuple[str, int], ...]  # (object, robot) pairs

    def to_json(self) -> dict:
        return {
            "task": self.task, "label": self.label, "roles": [list(r) for r in self.roles],
            "actions": [[dict(vars(a)) for a in robot] for robot in self.actions],
        }


def goto(place: str) -> Action:
    return Action("goto", place=place)


def hold(seconds: float) -> Action:
    return Action("hold", seconds=round(float(seconds), 3))


def wait_for(robot: int, step: int) -> Action:
    return Action("wait_for", robot=robot, step=step)


class _Builder:
    """Accumulates each robot's actions; ``add`` returns the index of the action added."""

    def __init__(self, n_robots: int):
        self.actions: list[list[Action]] = [[] for _ in range(n_robots)]

    def add(self, robot: int, action: Action) -> int:
        self.actions[robot].append(action)
        return len(self.actions[robot]) - 1

    def freeze(self) -> tuple[tuple[Action, ...], ...]:
        return tuple(tuple(a) for a in self.actions)


def _decoy_trip(builder: _Builder, robot: int, decoys: list[str], rng: np.random.Generator,
                trips: int) -> None:
    for place in rng.choice(decoys, size=trips, replace=trips > len(decoys)):
        builder.add(robot, hold(rng.uniform(0.0, 2.0)))
        builder.add(robot, goto(str(place)))
    builder.add(robot, hold(rng.uniform(0.5, 2.5)))
    builder.add(robot, goto("home"))


def sample_plan(task: Task, label: int, n_robots: int, decoys: list[str], duration: float,
                rng: np.random.Generator) -> Plan:
    """A candidate plan of ``task`` aiming at class ``label`` (0 normal, 1 mistake)."""
    if n_robots < 1:
        raise ValueError(f"a plan needs at least one robot, got {n_robots}")
    b = _Builder(n_robots)
    order = [int(r) for r in rng.permutation(n_robots)]
    away = lambda: "home" if rng.random() < 0.5 else str(rng.choice(decoys))  # noqa: E731
    mistake_seconds = rng.uniform(*_MISTAKE_HOLD) * duration
    start = lambda: hold(rng.uniform(0.0, 1.5))  # noqa: E731

    if task.name == "mutex":
        first, second = ("lion", "ball") if rng.random() < 0.5 else ("ball", "lion")
        solo = n_robots == 1
        r1, r2 = order[0], order[0] if solo else order[1]
        roles = ((first, r1), (second, r2))
        b.add(r1, start())
        arrive1 = b.add(r1, goto(first))
        if label == 0:
            b.add(r1, hold(rng.uniform(1.0, 3.0)))
            left1 = b.add(r1, goto(away()))
            if not solo:
                b.add(r2, wait_for(r1, left1))
            b.add(r2, hold(rng.uniform(0.0, 1.0)))
            b.add(r2, goto(second))
            b.add(r2, hold(rng.uniform(1.0, 3.0)))
            b.add(r2, goto(away()))
        else:
            if solo:
                raise ValueError("a mutex mistake needs two robots at once; got one robot")
            b.add(r2, start())
            arrive2 = b.add(r2, goto(second))
            b.add(r1, wait_for(r2, arrive2))
            b.add(r1, hold(mistake_seconds))
            b.add(r1, goto(away()))
            b.add(r2, wait_for(r1, arrive1))
            b.add(r2, hold(mistake_seconds + rng.uniform(0.5, 2.0)))
            b.add(r2, goto(away()))
        used = {r1, r2}
    elif task.name == "ordering":
        same = n_robots == 1 or rng.random() < 0.3
        r_ball, r_lion = order[0], order[0] if same else order[1]
        roles = (("ball", r_ball), ("lion", r_lion))
        if label == 0:
            b.add(r_ball, start())
            at_ball = b.add(r_ball, goto("ball"))
            b.add(r_ball, hold(rng.uniform(1.0, 2.5)))
            if not same:
                b.add(r_ball, goto(away()))
                b.add(r_lion, wait_for(r_ball, at_ball))
            b.add(r_lion, hold(rng.uniform(0.0, 1.5)))
            b.add(r_lion, goto("lion"))
            b.add(r_lion, hold(rng.uniform(1.5, 3.0)))
            b.add(r_lion, goto(away()))
        else:
            b.add(r_lion, start())
            b.add(r_lion, goto("lion"))
            b.add(r_lion, hold(mistake_seconds))
            left = b.add(r_lion, goto(away() if not same else "ball"))
            if not same:
                b.add(r_ball, wait_for(r_lion, left))
                b.add(r_ball, hold(rng.uniform(0.0, 1.5)))
                b.add(r_ball, goto("ball"))
            b.add(r_ball, hold(rng.uniform(1.0, 2.5)))
            b.add(r_ball, goto(away()))
        used = {r_ball, r_lion}
    else:
        raise ValueError(f"no plan template for task {task.name!r}")

    for robot in order:
        if robot not in used:
            _decoy_trip(b, robot, decoys, rng, trips=int(rng.integers(1, 3 + duration // 20)))
    return Plan(task=task.name, label=label, actions=b.freeze(), roles=tuple(roles))


def accept(task: Task, label: int, trace: list[set[str]]) -> tuple[bool, str]:
    """Keep an executed plan as class ``label``? Returns (kept, reason when not)."""
    frames = task.frame_labels(trace)
    violated = not task.satisfied(trace)
    if violated != bool(label):
        return False, f"executed trace is {'a mistake' if violated else 'normal'}, wanted {label}"
    if bool(frames.any()) != violated:
        return False, "frame labels disagree with the video label"
    visited = {p for frame in trace for p in frame}
    if not {"lion", "ball"} <= visited:
        return False, "not both objects visited"
    if label == 1:
        share = float(frames.mean())
        if not MISTAKE_FRACTION[0] <= share <= MISTAKE_FRACTION[1]:
            return False, f"mistake covers {share:.0%} of the frames"
    return True, ""
