"""The arm's world: a Franka Panda at a table, the food, a bowl to put it in and a cup.

Everything but the arm is built from primitive shapes. The table top is the
plane ``z = 0``; the arm stands on it at ``BASE``. The world runs in DIRECT
mode and exposes ``client`` and ``appearance`` as :class:`timid.sim.world.World`
does, so that :func:`timid.sim.arm.cameras.arm_renderer` can draw it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from timid.sim.bullet import pybullet
from timid.sim.objects import connect
from timid.sim.world import Appearance

PANDA_URDF = "franka_panda/panda.urdf"
BASE = (-0.5, 0.0, 0.0)
ARM_JOINTS = tuple(range(7))
FINGERS = (9, 10)
TOOL_LINK = 11  # panda_grasptarget: between the finger pads
HOME = (0.0, -0.5, 0.0, -2.3, 0.0, 1.8, 0.785)  # arm joint angles, hand above the table
FOOD_HALF = (0.025, 0.025, 0.025)  # a 5 cm cube of cheese-orange "food"
FOOD_RGBA = (1.0, 0.45, 0.0, 1.0)
FOOD_MASS = 0.05
CUP_RADIUS, CUP_HEIGHT = 0.03, 0.10
CUP_RGBA = (0.15, 0.35, 0.95, 1.0)
BOWL_RADIUS = 0.07
BOWL_RGBA = (0.95, 0.95, 0.95, 1.0)
TABLE_RGBA = (0.62, 0.45, 0.30, 1.0)
FLOOR_RGBA = (0.80, 0.80, 0.78, 1.0)
TIME_STEP = 1 / 240
FOOD_FRICTION = 1.2


@dataclass(frozen=True)
class Placement:
    """Where the food starts, where it should go (the bowl) and where the cup stands (x, y on the table)."""

    food: tuple[float, float]
    bowl: tuple[float, float]
    cup: tuple[float, float]


def look(light_direction, ambient: float, diffuse: float) -> Appearance:
    """The arm scene's appearance under one light."""
    return Appearance(floor_rgba=FLOOR_RGBA, wall_rgba=TABLE_RGBA, light_direction=tuple(light_direction),
                      ambient=ambient, diffuse=diffuse)


class ArmScene:
    """One table scene: the arm at its home pose and the objects of ``placement``."""

    def __init__(self, placement: Placement, appearance: Appearance):
        self.placement = placement
        self.appearance = appearance
        self.client = c = connect()
        c.setGravity(0, 0, -9.81)
        c.setTimeStep(TIME_STEP)
        self._box((0.6, 0.6, 0.02), appearance.wall_rgba, (0.0, 0.0, -0.02), mass=0)  # table top
        self._box((3.0, 3.0, 0.01), appearance.floor_rgba, (0.0, 0.0, -0.75), mass=0)  # floor
        self.arm = c.loadURDF(PANDA_URDF, BASE, useFixedBase=True)
        for joint, angle in zip(ARM_JOINTS, HOME):
            c.resetJointState(self.arm, joint, angle)
        for finger in FINGERS:
            c.resetJointState(self.arm, finger, 0.04)
        self.bowl = self._cylinder(BOWL_RADIUS, 0.01, BOWL_RGBA, (*placement.bowl, 0.005), mass=0)
        self.cup = self._cylinder(CUP_RADIUS, CUP_HEIGHT, CUP_RGBA, (*placement.cup, CUP_HEIGHT / 2), mass=0.2)
        self.food = self._box(FOOD_HALF, FOOD_RGBA, (*placement.food, FOOD_HALF[2]), mass=FOOD_MASS)
        c.changeDynamics(self.food, -1, lateralFriction=FOOD_FRICTION)
        for finger in FINGERS:
            c.changeDynamics(self.arm, finger, lateralFriction=FOOD_FRICTION)

    def close(self) -> None:
        self.client.disconnect()

    def __enter__(self) -> ArmScene:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _box(self, half_extents, rgba, position, mass: float) -> int:
        c = self.client
        visual = c.createVisualShape(pybullet.GEOM_BOX, halfExtents=half_extents, rgbaColor=rgba)
        collision = c.createCollisionShape(pybullet.GEOM_BOX, halfExtents=half_extents)
        return c.createMultiBody(mass, collision, visual, basePosition=position)

    def _cylinder(self, radius, height, rgba, position, mass: float) -> int:
        c = self.client
        visual = c.createVisualShape(pybullet.GEOM_CYLINDER, radius=radius, length=height, rgbaColor=rgba)
        collision = c.createCollisionShape(pybullet.GEOM_CYLINDER, radius=radius, height=height)
        return c.createMultiBody(mass, collision, visual, basePosition=position)

    # -- state ----------------------------------------------------------
    def state(self) -> np.ndarray:
        """The drawn state: 9 joint angles (arm, fingers), then food and cup poses (xyz + quaternion)."""
        c = self.client
        joints = [c.getJointState(self.arm, j)[0] for j in (*ARM_JOINTS, *FINGERS)]
        poses = [np.concatenate(c.getBasePositionAndOrientation(body)) for body in (self.food, self.cup)]
        return np.concatenate([joints, *poses])

    def set_state(self, state: np.ndarray) -> None:
        """Put the scene in a state from :meth:`state` (for drawing; physics is not stepped)."""
        c = self.client
        for joint, angle in zip((*ARM_JOINTS, *FINGERS), state[:9]):
            c.resetJointState(self.arm, joint, float(angle))
        for body, pose in zip((self.food, self.cup), (state[9:16], state[16:23])):
            c.resetBasePositionAndOrientation(body, pose[:3].tolist(), pose[3:].tolist())
