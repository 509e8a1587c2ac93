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


class ArmRenderer(Renderer):
    """:class:`timid.sim.record.Renderer` with the arm scene's cameras (its ``render`` and ``project``)."""

    def __init__(self, scene, image_size: int):
        self.world = scene
        self.size = image_size
        c = scene.client
        self._matrices = {
            name: (c.computeViewMatrix(cam.eye, cam.target, cam.up),
                   c.computeProjectionMatrixFOV(cam.fov, 1.0, 0.05, 6.0))
            for name, cam in ARM_CAMERAS.items()
        }
