"""Multi-robot plans from one generic sampler: *what* the robots do, then *when*.

A plan is sampled in two steps, neither of which knows the task or the class:

1. :func:`sample_content` draws the order-free content of an execution: the
   episode length and, per robot, an unordered set of visits (a place of the
   layout and how long to stay there): one or more visits to each object,
   given to robots at random (the roles), and decoy trips that keep every
   robot busy for most of the episode.
2. :func:`sample_schedule` draws when it happens: the order of each robot's
   visits and a start delay. It gives each robot ``goto`` and ``hold``
   actions, ending with a ``goto`` to its own depot slot (``home``).

The executed trace, not the plan, decides the class (:func:`classify`, with
the task's LTLf formulas). The generator draws schedules of one content until
it has a normal and a mistake execution of it and keeps one of each for the
two episodes of a pair, so normal and mistake executions have the same
content, hence the same distributions of stays, visits and episode length:
only the timing (which visits overlap, which comes first) tells them apart.
Nothing here depends on the task but two generic checks read its formulas'
propositions: a content must be able to make them true (:func:`can_show`), and
objects the task watches per robot count their visits per robot
(:func:`shows_every_visit`) and must not have them stretched by a crowd
(:func:`keeps_its_stays`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from timid.sim.propositions import form, possible, robot_at, run_lengths
from timid.specs import Task

OBJECT_STAY = (2.0, 6.0)  # seconds at an object per visit
DECOY_STAY = (0.3, 2.0)  # seconds at a decoy per visit
START_DELAY = (0.0, 1.5)  # seconds before a robot's first trip
BUSY_SHARE = (0.80, 0.95)  # share of the episode a robot's trips are planned to fill
VISIT_EVERY = 45.0  # one more visit per object, on average, per this many seconds of episode
MIN_MISTAKE_SECONDS = 1.5  # a mistake execution shows its mistake at least this long
MAX_OVERSTAY = 2.5  # seconds near an object beyond a visit's planned stay (the way in and out, unhindered: ~1.6 s)


@dataclass(frozen=True)
class Action:
    kind: str  # "goto" or "hold"
    place: str = ""  # goto: a place of the layout or "home"
    seconds: float = 0.0  # hold: duration

    def __post_init__(self) -> None:
        if self.kind not in ("goto", "hold"):
            raise ValueError(f"unknown action kind {self.kind!r}")


@dataclass(frozen=True)
class Visit:
    place: str
    seconds: float  # stay


@dataclass(frozen=True)
class Content:
    """What an execution holds, in no order: its length and each robot's visits."""

    seconds: float
    visits: tuple[tuple[Visit, ...], ...]  # per robot

    @property
    def roles(self) -> tuple[tuple[str, int], ...]:
        """(object, robot) for every object visit, objects being the places that are not decoys."""
        return tuple(sorted({(v.place, r) for r, visits in enumerate(self.visits) for v in visits
                             if not v.place.startswith("decoy")}))


@dataclass(frozen=True)
class Plan:
    """Actions per robot, with the content they came from."""

    content: Content
    actions: tuple[tuple[Action, ...], ...]

    def to_json(self) -> dict:
        return {"seconds": self.content.seconds, "roles": [list(r) for r in self.content.roles],
                "actions": [[dict(vars(a)) for a in robot] for robot in self.actions]}


def goto(place: str) -> Action:
    return Action("goto", place=place)


def hold(seconds: float) -> Action:
    return Action("hold", seconds=round(float(seconds), 3))


def sample_content(objects: list[str], decoys: list[str], n_robots: int, seconds: float,
                   trip_seconds: float, rng: np.random.Generator) -> Content:
    """Draw an execution's content; ``trip_seconds`` is the layout's mean time of one trip."""
    if n_robots < 1:
        raise ValueError(f"a plan needs at least one robot, got {n_robots}")
    visits: list[list[Visit]] = [[] for _ in range(n_robots)]
    for label in objects:
        for _ in range(1 + int(rng.poisson(seconds / VISIT_EVERY))):
            visits[int(rng.integers(n_robots))].append(Visit(label, round(float(rng.uniform(*OBJECT_STAY)), 2)))
    for robot in visits:
        budget = rng.uniform(*BUSY_SHARE) * seconds - np.mean(START_DELAY) - trip_seconds  # the way home
        used = sum(trip_seconds + v.seconds for v in robot)
        while used + trip_seconds + np.mean(DECOY_STAY) <= budget:
            stay = round(float(rng.uniform(*DECOY_STAY)), 2)
            robot.append(Visit(str(rng.choice(decoys)), stay))
            used += trip_seconds + stay
    return Content(seconds=round(float(seconds), 2), visits=tuple(tuple(robot) for robot in visits))


def _order(visits: tuple[Visit, ...], rng: np.random.Generator) -> list[Visit]:
    """A random order of the visits, avoiding the same place twice in a row when it can."""
    best = list(visits)
    for _ in range(20):
        order = [visits[i] for i in rng.permutation(len(visits))]
        if all(a.place != b.place for a, b in zip(order[:-1], order[1:])):
            return order
        best = order
    return best


def sample_schedule(content: Content, rng: np.random.Generator) -> Plan:
    """Draw when each robot makes its visits: their order and a start delay."""
    actions = []
    for visits in content.visits:
        robot = [hold(rng.uniform(*START_DELAY))]
        for visit in _order(visits, rng):
            robot += [goto(visit.place), hold(visit.seconds)]
        robot.append(goto("home"))
        actions.append(tuple(robot))
    return Plan(content=content, actions=tuple(actions))


def _stretches(name: str, trace: list[set[str]]) -> np.ndarray:
    """Frame lengths of the stretches of ``trace`` where ``name`` holds."""
    return run_lengths(name in frame for frame in trace)


def shows_every_visit(content: Content, trace: list[set[str]], per_robot: frozenset[str] = frozenset()) -> bool:
    """Does the trace show each planned object visit as its own stretch of frames?

    Two visits of one object that overlap merge into one stretch; whether
    they do depends on timing, so an execution counts only when the number
    of stretches at each object is the number of visits planned. An object
    in ``per_robot`` (one the task watches per robot, where overlapping
    visits are the point) is counted per robot instead: each robot's
    stretches there must be its own planned visits.
    """
    for label in {place for place, _ in content.roles}:
        if label in per_robot:
            if any(len(_stretches(robot_at(label, r), trace)) != sum(v.place == label for v in visits)
                   for r, visits in enumerate(content.visits)):
                return False
        elif len(_stretches(label, trace)) != sum(v.place == label for robot in content.visits for v in robot):
            return False
    return True


def keeps_its_stays(plan: Plan, trace: list[set[str]], fps: float, per_robot: frozenset[str]) -> bool:
    """Is every visit to an object of ``per_robot`` near it at most :data:`MAX_OVERSTAY` longer than planned?

    Only there may two robots share an object (elsewhere their visits would
    merge, :func:`shows_every_visit`), and a robot standing at it can hold up
    the other one's way in or out for seconds: without this check shared
    visits, hence mistakes of a task like exclusive, would last longer.
    """
    for label in per_robot:
        for r, actions in enumerate(plan.actions):
            stays = [stay.seconds for move, stay in zip(actions, actions[1:])
                     if move.kind == "goto" and move.place == label]
            frames = _stretches(robot_at(label, r), trace)
            if len(frames) != len(stays) or any(n / fps > s + MAX_OVERSTAY for n, s in zip(frames, stays)):
                return False
    return True


def can_show(content: Content, names: frozenset[str]) -> bool:
    """Can an execution of ``content`` make each proposition of ``names`` true (``lion2`` needs
    lion visits of two robots)? A content that cannot gives no mistake of a task about it."""
    at: dict[str, set[int]] = {}
    for place, robot in content.roles:
        at.setdefault(place, set()).add(robot)
    return all(possible(name, at) for name in names)


def watched_per_robot(task: Task) -> frozenset[str]:
    """The objects whose per-robot or counted propositions the task mentions."""
    return frozenset(f[0] for f in map(form, task.propositions) if f and (f[1] is not None or f[2]))


def classify(task: Task, trace: list[set[str]], fps: float, objects: list[str]) -> int | None:
    """The class of an executed trace (0 normal, 1 mistake), or None when it is not usable.

    Not usable: an object never visited, video label and frame labels that
    disagree, or a mistake shown for less than :data:`MIN_MISTAKE_SECONDS`.
    """
    visited = {p for frame in trace for p in frame}
    if not set(objects) <= visited:
        return None
    frames = task.frame_labels(trace, fps)
    violated = not task.satisfied(trace, fps)
    if bool(frames.any()) != violated:
        return None
    if violated and frames.sum() < MIN_MISTAKE_SECONDS * fps:
        return None
    return int(violated)
