"""PyBullet and its helpers, imported here once, without the build-time banner it prints.

The simulation's modules take them from here, so that importing :mod:`timid.sim` (its
settings, :mod:`timid.sim.config`, included) does not load the physics engine.
"""

from timid.quiet import silenced_file_descriptors

with silenced_file_descriptors():
    import pybullet
    import pybullet_data
    from pybullet_utils.bullet_client import BulletClient

__all__ = ["BulletClient", "pybullet", "pybullet_data"]
