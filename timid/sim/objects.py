"""The two objects of the arena, the lion (PyBullet's teddy mesh) and the green ball, and their footprints.

An object is placed by its *visual* frame: the centre of its mesh bounds
lands on the layout point and the mesh rests on the floor. (PyBullet's
``resetBasePositionAndOrientation`` moves the centre-of-mass frame, which for
the teddy is offset from the mesh, so the placement measures the mesh after
loading and shifts the body by the difference.)
"""

from __future__ import annotations

import os
import sys
from contextlib import contextmanager
from functools import cache

import numpy as np

from timid.sim.bullet import BulletClient, pybullet, pybullet_data

LION_RGBA = (0.95, 0.62, 0.10, 1.0)  # golden, far from the ball's green
BALL_RGBA = (0.10, 0.85, 0.15, 1.0)
BALL_RADIUS = 0.12
TEDDY_URDF = "teddy_vhacd.urdf"
TEDDY_SCALE = 5.5
TEDDY_EULER = (np.pi / 2, 0.0, -np.pi / 2)  # standing up, facing -x
OBJECTS = ("lion", "ball")


@contextmanager
def _quiet_stdout():
    """Silence C-level stdout (PyBullet prints ``argv[0]=`` on connect)."""
    sys.stdout.flush()
    saved = os.dup(1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


def connect() -> BulletClient:
    """A DIRECT (windowless) PyBullet client that finds ``pybullet_data``, without console chatter."""
    with _quiet_stdout():
        client = BulletClient(connection_mode=pybullet.DIRECT)
    client.setAdditionalSearchPath(pybullet_data.getDataPath())
    return client


def add_object(client: BulletClient, label: str, x: float, y: float) -> int:
    """Create ``label`` with its visual centre at ``(x, y)`` on the floor; returns the body id."""
    if label == "lion":
        orientation = client.getQuaternionFromEuler(TEDDY_EULER)
        body = client.loadURDF(TEDDY_URDF, globalScaling=TEDDY_SCALE, useFixedBase=True,
                               baseOrientation=orientation)
        low, high = client.getAABB(body)
        base, _ = client.getBasePositionAndOrientation(body)  # the centre-of-mass frame
        shift = (x - (low[0] + high[0]) / 2, y - (low[1] + high[1]) / 2, -low[2])
        client.resetBasePositionAndOrientation(body, tuple(np.add(base, shift)), orientation)
        client.changeVisualShape(body, -1, rgbaColor=LION_RGBA)
        return body
    if label == "ball":
        visual = client.createVisualShape(pybullet.GEOM_SPHERE, radius=BALL_RADIUS, rgbaColor=BALL_RGBA)
        collision = client.createCollisionShape(pybullet.GEOM_SPHERE, radius=BALL_RADIUS)
        return client.createMultiBody(0, collision, visual, basePosition=(x, y, BALL_RADIUS))
    raise ValueError(f"unknown object {label!r} (known: {', '.join(OBJECTS)})")


@cache
def footprint(label: str) -> tuple[float, float]:
    """Half extents (x, y) of the object's mesh bounds on the floor, in metres."""
    client = connect()
    try:
        body = add_object(client, label, 0.0, 0.0)
        low, high = client.getAABB(body)
    finally:
        client.disconnect()
    return (round((high[0] - low[0]) / 2, 4), round((high[1] - low[1]) / 2, 4))
