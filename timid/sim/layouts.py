"""The arena and the object layouts: where the lion, the ball, the depot and the decoys are.

All lengths are metres in the arena frame (origin at the centre, z up). A
robot is *near* an object (the atomic proposition of that object holds) when
its centre is within :data:`PROXIMITY_RADIUS` of the object's centre.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from timid.errors import TimidError

ARENA_HALF = 1.6  # the floor inside the walls is 3.2 m x 3.2 m
WALL_THICKNESS = 0.06
WALL_HEIGHT = 0.25
ROBOT_RADIUS = 0.13
OBJECT_RADIUS = {"lion": 0.22, "ball": 0.12}
PROXIMITY_RADIUS = 0.5
KEEP_OUT_RADIUS = PROXIMITY_RADIUS + 0.12  # paths stay outside other objects' zones
MIN_OBJECT_GAP = 2 * KEEP_OUT_RADIUS + 0.2  # between object centres
WALL_MARGIN = ROBOT_RADIUS + 0.1  # every place a robot must reach keeps this from the walls


@dataclass(frozen=True)
class Layout:
    """One spatial distribution of the objects, the depot and the decoy points."""

    name: str
    objects: tuple[tuple[str, float, float], ...]  # (proposition, x, y)
    depot: tuple[float, float]
    decoys: tuple[tuple[float, float], ...]

    def object_xy(self, name: str) -> tuple[float, float]:
        for label, x, y in self.objects:
            if label == name:
                return (x, y)
        raise TimidError(f"layout {self.name}: no object {name!r}")

    def places(self) -> dict[str, tuple[float, float]]:
        """Every named place a plan may send a robot to."""
        named = {label: (x, y) for label, x, y in self.objects}
        named["depot"] = self.depot
        named.update({f"decoy{i}": xy for i, xy in enumerate(self.decoys)})
        return named


def validate_layout(layout: Layout) -> Layout:
    """Raise :class:`TimidError` when something is outside the arena or on top of something else."""
    problems = []
    inner = ARENA_HALF - WALL_MARGIN
    for label, x, y in layout.objects:
        if label not in OBJECT_RADIUS:
            problems.append(f"unknown object {label!r} (known: {', '.join(OBJECT_RADIUS)})")
        if abs(x) > inner - OBJECT_RADIUS.get(label, 0) or abs(y) > inner - OBJECT_RADIUS.get(label, 0):
            problems.append(f"object {label} at ({x}, {y}) is outside the arena (|x|, |y| <= {inner:.2f} m)")
    labels = [label for label, _, _ in layout.objects]
    if len(set(labels)) != len(labels):
        problems.append(f"objects repeat a name: {labels}")
    for i, (a, ax, ay) in enumerate(layout.objects):
        for b, bx, by in layout.objects[i + 1:]:
            if math.dist((ax, ay), (bx, by)) < MIN_OBJECT_GAP:
                problems.append(f"objects {a} and {b} are on top of each other "
                                f"({math.dist((ax, ay), (bx, by)):.2f} m apart, need {MIN_OBJECT_GAP:.2f} m)")
    for name, (x, y) in layout.places().items():
        if name in OBJECT_RADIUS:
            continue
        if abs(x) > inner or abs(y) > inner:
            problems.append(f"{name} at ({x}, {y}) is outside the arena")
        for label, ox, oy in layout.objects:
            if math.dist((x, y), (ox, oy)) < KEEP_OUT_RADIUS + ROBOT_RADIUS:
                problems.append(f"{name} at ({x}, {y}) is on top of the {label}")
    if problems:
        raise TimidError(f"layout {layout.name}: " + "; ".join(problems))
    return layout


LAYOUTS: tuple[Layout, ...] = tuple(validate_layout(layout) for layout in (
    Layout("l0", objects=(("lion", -0.7, 0.65), ("ball", 0.75, 0.55)),
           depot=(0.0, -1.2), decoys=((-1.15, -0.45), (1.15, -0.5), (0.0, 1.2))),
    Layout("l1", objects=(("lion", 0.8, 0.8), ("ball", -0.8, -0.1)),
           depot=(0.9, -1.2), decoys=((-1.1, 1.1), (0.2, 0.1), (-0.9, -1.15))),
    Layout("l2", objects=(("lion", -0.1, 0.95), ("ball", 0.15, -0.55)),
           depot=(-1.15, -1.15), decoys=((1.15, 1.1), (1.15, -1.1), (-1.15, 0.3))),
))


def get_layouts(count: int) -> tuple[Layout, ...]:
    """The first ``count`` layouts."""
    if not 1 <= count <= len(LAYOUTS):
        raise TimidError(f"layouts must be between 1 and {len(LAYOUTS)}, got {count}")
    return LAYOUTS[:count]
