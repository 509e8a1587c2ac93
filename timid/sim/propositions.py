"""The propositions of a multi-robot trace: which robots are at which object, in each frame.

For every object (``lion``, ``ball``) a frame may hold:

* ``lion``: some robot is at the lion (within the proximity radius);
* ``lion_r1``: robot 1 is at the lion (robots are numbered from 0);
* ``lion2``: at least two robots are at the lion at once.

``lion`` and ``ball`` are the paper's propositions; the per-robot and counted
forms are what a task about several robots at one object (exclusive access)
needs. The per-robot ones also give the order-free probe stays per robot.
"""

from __future__ import annotations

import re
from collections.abc import Iterable

import numpy as np

_FORM = re.compile(r"(?P<object>[A-Za-z]+?)(?:_r(?P<robot>\d+)|(?P<crowd>2))?")


def run_lengths(holds: Iterable[bool]) -> np.ndarray:
    """Lengths of the runs of True in a boolean sequence (the frames a proposition holds, say)."""
    edges = np.diff(np.concatenate([[0], np.asarray(list(holds), dtype=int), [0]]))
    return np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)


def robot_at(label: str, robot: int) -> str:
    """The proposition that robot ``robot`` is at object ``label``."""
    return f"{label}_r{robot}"


def crowded(label: str) -> str:
    """The proposition that two robots or more are at object ``label``."""
    return f"{label}2"


def frame(near: Iterable[tuple[str, int]]) -> set[str]:
    """The propositions of one frame, from the (object, robot) pairs that are near."""
    near = set(near)
    out = set()
    for label in {label for label, _ in near}:
        robots = [robot for other, robot in near if other == label]
        out |= {label, *(robot_at(label, robot) for robot in robots)}
        if len(robots) >= 2:
            out.add(crowded(label))
    return out


def form(name: str) -> tuple[str, int | None, bool] | None:
    """``(object, robot, crowded)`` a proposition's name stands for (``lion_r1``:
    ``("lion", 1, False)``), or None for a name of no such form."""
    match = _FORM.fullmatch(name)
    if not match:
        return None
    robot = match.group("robot")
    return match.group("object"), None if robot is None else int(robot), match.group("crowd") is not None


def derived_names(objects: Iterable[str], robots: int) -> dict[str, list[str]]:
    """The per-robot and counted propositions of ``robots`` robots, by kind (for messages)."""
    objects = sorted(objects)
    return {"per robot": [robot_at(label, r) for label in objects for r in range(robots)],
            "two robots or more": [crowded(label) for label in objects]}


def possible(name: str, visits: dict[str, set[int]]) -> bool:
    """Can an execution make ``name`` true, ``visits`` giving the robots planned at each object?"""
    label, robot, crowd = form(name) or (name, None, False)
    at = visits.get(label, set())
    if crowd:
        return len(at) >= 2
    return bool(at) if robot is None else robot in at
