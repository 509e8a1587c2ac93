"""The arm scene's three cameras, drawn with the robot data's renderer.

``front`` looks at the arm from across the table, ``left`` and ``right`` from
either side, elevated, as BridgeData's fixed cameras see the workspace.
"""

from __future__ import annotations

from timid.sim.record import Camera, Renderer

ARM_CAMERAS: dict[str, Camera] = {
    "front": Camera(eye=(0.5, 0.0, 0.6), target=(-0.05, 0.0, 0.12), up=(0, 0, 1), fov=60),
    "left": Camera(eye=(0.1, -0.6, 0.5), target=(-0.05, 0.0, 0.12), up=(0, 0, 1), fov=66),
    "right": Camera(eye=(0.1, 0.6, 0.5), target=(-0.05, 0.0, 0.12), up=(0, 0, 1), fov=66),
}
ARM_VIEWS = tuple(ARM_CAMERAS)
NEAR, FAR = 0.05, 6.0  # metres: the table scene is small


def arm_renderer(scene, image_size: int) -> Renderer:
    """A :class:`timid.sim.record.Renderer` of ``scene`` from the arm's cameras."""
    return Renderer(scene, image_size, ARM_CAMERAS, near=NEAR, far=FAR)
