"""Frame labels of the grasp task, read from the simulated contacts and object states.

Each frame is the set of propositions true at its end:

* ``grip``: both finger pads touch the food (PyBullet contact points);
* ``lifted``: the food's centre is :data:`LIFT` above where it rests on the table;
* ``held``: ``grip & lifted``;
* ``due``: the script is carrying the food to the bowl or lowering it there
  (phases ``carry`` and ``lower``): the frames in which the task says the food
  is in the hand.

The grasp task's mistake formula is ``due & !held``: a frame shows the
mistake when the food should be in the hand and the physics says it is not.
Only ``due`` comes from the script; whether the food is held is what happened.
"""

from __future__ import annotations

from timid.sim.arm.scene import FINGERS, FOOD_HALF, ArmScene
from timid.specs import get_task

LIFT = 0.03  # metres above the resting height
DUE_PHASES = ("carry", "lower")
PROPOSITIONS = ("due", "grip", "held", "lifted")

GRASP = get_task("grasp")  # the task library's; its propositions are those of this module


def frame_propositions(scene: ArmScene, phase: str) -> frozenset[str]:
    """The propositions true in the scene now, the script being in ``phase``."""
    c = scene.client
    grip = all(c.getContactPoints(scene.arm, scene.food, finger, -1) for finger in FINGERS)
    lifted = c.getBasePositionAndOrientation(scene.food)[0][2] > FOOD_HALF[2] + LIFT
    names = {"grip": grip, "lifted": lifted, "held": grip and lifted, "due": phase in DUE_PHASES}
    return frozenset(name for name, true in names.items() if true)
