"""The PyBullet world: arena, TurtleBot-like robots, the lion (teddy) and the green ball.

The world runs in DIRECT mode (no window) and is rendered with the CPU
(tiny) renderer. Robots are built from primitive shapes, as cheap to render
as the paper's TurtleBots are simple: a coloured disc base, a dark deck, a
mast and a white bumper that shows the heading.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from timid.io import atomic_path
from timid.sim.bullet import pybullet
from timid.sim.layouts import ARENA_HALF, MAX_ROBOTS, ROBOT_RADIUS, WALL_HEIGHT, WALL_THICKNESS, Layout
from timid.sim.objects import add_object, connect

ROBOT_COLOURS = (
    (0.10, 0.30, 0.95, 1.0),  # blue
    (0.90, 0.10, 0.12, 1.0),  # red
    (0.62, 0.20, 0.85, 1.0),  # purple
    (0.05, 0.75, 0.85, 1.0),  # cyan
    (0.95, 0.95, 0.95, 1.0),  # white
    (1.00, 0.45, 0.75, 1.0),  # pink
)
TILE_TEXTURE = dict(tiles=12, pixels=40, grout=3, light=(176, 186, 198), dark=(160, 171, 186),
                    grout_rgb=(108, 116, 128))


def tile_texture() -> Path:
    """A floor texture of light tiles with thin grout lines (written once per machine, atomically)."""
    spec = TILE_TEXTURE
    path = Path(tempfile.gettempdir()) / f"timid-tiles-{sum(map(ord, repr(sorted(spec.items()))))}.png"
    if not path.exists():
        cell = np.zeros((spec["pixels"], spec["pixels"], 3), np.uint8)
        cell[:] = spec["grout_rgb"]
        g = spec["grout"]
        tiles = []
        for i in range(spec["tiles"]):
            row = []
            for j in range(spec["tiles"]):
                tile = cell.copy()
                tile[g:, g:] = spec["light"] if (i + j) % 2 == 0 else spec["dark"]
                row.append(tile)
            tiles.append(np.concatenate(row, axis=1))
        with atomic_path(path) as tmp:
            staging = tmp.with_name(tmp.name + ".png")  # OpenCV picks the format from the suffix
            cv2.imwrite(str(staging), np.concatenate(tiles, axis=0)[..., ::-1])
            os.replace(staging, tmp)
    return path


@dataclass(frozen=True)
class Appearance:
    """How a domain looks: surfaces and light (cameras and sensor effects live in record.py)."""

    floor_rgba: tuple[float, float, float, float]
    wall_rgba: tuple[float, float, float, float]
    floor_tiles: bool = False  # the tile texture instead of a plain floor
    light_direction: tuple[float, float, float] = (0.4, -0.6, 1.0)
    ambient: float = 0.6
    diffuse: float = 0.45


SIM_LOOK = Appearance(floor_rgba=(0.78, 0.78, 0.76, 1.0), wall_rgba=(0.35, 0.37, 0.42, 1.0))
SHIFTED_LOOK = Appearance(floor_rgba=(1.0, 1.0, 1.0, 1.0), wall_rgba=(0.55, 0.42, 0.30, 1.0),
                          floor_tiles=True, light_direction=(-0.9, 0.5, 0.6), ambient=0.55, diffuse=0.55)


class World:
    """One simulated arena with ``n_robots`` robots and the objects of ``layout``."""

    def __init__(self, layout: Layout, n_robots: int, appearance: Appearance = SIM_LOOK):
        if not 1 <= n_robots <= MAX_ROBOTS:
            raise ValueError(f"a world holds 1 to {MAX_ROBOTS} robots, got {n_robots}")
        self.layout = layout
        self.appearance = appearance
        self.client = connect()
        self._build_arena()
        self.objects = {label: add_object(self.client, label, x, y) for label, x, y in layout.objects}
        self.robots = [self._add_robot(ROBOT_COLOURS[i]) for i in range(n_robots)]

    def close(self) -> None:
        self.client.disconnect()

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- building -------------------------------------------------------
    def _box(self, half_extents, rgba, position) -> int:
        c = self.client
        visual = c.createVisualShape(pybullet.GEOM_BOX, halfExtents=half_extents, rgbaColor=rgba)
        collision = c.createCollisionShape(pybullet.GEOM_BOX, halfExtents=half_extents)
        return c.createMultiBody(0, collision, visual, basePosition=position)

    def _build_arena(self) -> None:
        look = self.appearance
        half = ARENA_HALF + WALL_THICKNESS
        floor = self._box((half + 0.4, half + 0.4, 0.01), look.floor_rgba, (0, 0, -0.01))
        if look.floor_tiles:
            texture = self.client.loadTexture(str(tile_texture()))
            self.client.changeVisualShape(floor, -1, textureUniqueId=texture)
        t, h = WALL_THICKNESS / 2, WALL_HEIGHT / 2
        for sx, sy in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            extents = (t, half, h) if sx else (half, t, h)
            self._box(extents, look.wall_rgba, (sx * (ARENA_HALF + t), sy * (ARENA_HALF + t), h))

    def _add_robot(self, rgba) -> int:
        c = self.client
        r = ROBOT_RADIUS
        shapes = [  # (kind, dimensions, rgba, offset)
            (pybullet.GEOM_CYLINDER, dict(radius=r, length=0.09), rgba, (0, 0, 0.055)),
            (pybullet.GEOM_CYLINDER, dict(radius=r * 0.85, length=0.02), (0.12, 0.12, 0.12, 1), (0, 0, 0.11)),
            (pybullet.GEOM_BOX, dict(halfExtents=(0.025, 0.025, 0.08)), rgba, (-0.03, 0, 0.19)),
            (pybullet.GEOM_BOX, dict(halfExtents=(0.035, 0.07, 0.03)), (1, 1, 1, 1), (r * 0.75, 0, 0.08)),
        ]
        visual = c.createVisualShapeArray(
            shapeTypes=[s[0] for s in shapes],
            radii=[s[1].get("radius", 0) for s in shapes],
            lengths=[s[1].get("length", 0) for s in shapes],
            halfExtents=[s[1].get("halfExtents", (0, 0, 0)) for s in shapes],
            rgbaColors=[s[2] for s in shapes],
            visualFramePositions=[s[3] for s in shapes],
        )
        collision = c.createCollisionShape(pybullet.GEOM_CYLINDER, radius=r, height=0.2,
                                           collisionFramePosition=(0, 0, 0.1))
        return c.createMultiBody(1.0, collision, visual, basePosition=(0, 0, 0))

    # -- state ----------------------------------------------------------
    def set_robot_poses(self, poses: np.ndarray) -> None:
        """Place every robot at ``poses[i] = (x, y, yaw)``."""
        for body, (x, y, yaw) in zip(self.robots, poses):
            self.client.resetBasePositionAndOrientation(
                body, (float(x), float(y), 0.0), self.client.getQuaternionFromEuler((0, 0, float(yaw))))
