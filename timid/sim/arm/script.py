"""Scripted pick-and-place with inverse kinematics, and its planted execution mistakes.

The script is a list of :class:`Phase` s, each moving the tool (the point
between the finger pads, pointing down) in a straight line, smoothly, to a
target with the gripper open or closed. The nominal script hovers over the
food, descends, closes, lifts, carries the food over the bowl, lowers it,
opens and retreats. A mistake changes the script or the physics at one time,
its *injection*:

* ``miss``: the grasp descends :data:`MISS_OFFSET` beside the food (injection: the descent starts);
* ``knock``: the closed hand comes in low and sweeps the food off its spot before the grasp
  (injection: the sweep starts);
* ``slip``: the grip loosens during the carry, the fingers 3 mm off the food, and it slides out;
* ``release``: the gripper opens during the carry.

Whether the food was then held or not is for :mod:`timid.sim.arm.labels` to
read from the contacts, not for the script to say.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from timid.sim.arm.scene import ARM_JOINTS, FINGERS, FOOD_HALF, HOME, TIME_STEP, TOOL_LINK, ArmScene

MISTAKES = ("miss", "knock", "slip", "release")
HOVER_Z, CARRY_Z, PLACE_Z = 0.16, 0.20, 0.08
GRASP_Z = FOOD_HALF[2]
MISS_OFFSET = 0.075  # metres beside the food: the fingers close on air
OPEN, CLOSED = 0.04, 0.0  # finger joint targets
GRIP_FORCE = 30.0
SLIP_WIDTH = FOOD_HALF[0] + 0.003  # a loosened grip: each finger 3 mm off the food
ARM_FORCE = 240.0
IK_EVERY = 4  # physics steps per inverse-kinematics solve
DOWN = (1.0, 0.0, 0.0, 0.0)  # quaternion (x, y, z, w): the tool points at the table
CARRY_INJECTION = (0.2, 0.6)  # slip and release happen within this share of the carry


@dataclass(frozen=True)
class Phase:
    name: str
    target: tuple[float, float, float]
    closed: bool
    seconds: float


@dataclass(frozen=True)
class Mistake:
    """A planted mistake: its kind and, for slip and release, where in the carry it happens (0-1)."""

    kind: str
    at: float = 0.5


def script(food, bowl, speed: float, mistake: Mistake | None) -> list[Phase]:
    """The phases of one execution; ``speed`` divides every duration."""
    fx, fy = food
    bx, by = bowl
    grasp = (fx, fy + MISS_OFFSET) if mistake and mistake.kind == "miss" else (fx, fy)
    phases = [Phase("wait", None, False, 0.4)]
    if mistake and mistake.kind == "knock":
        phases += [Phase("approach", (fx - 0.12, fy, GRASP_Z + 0.005), True, 1.4),
                   Phase("sweep", (fx + 0.06, fy, GRASP_Z + 0.005), True, 0.7),
                   Phase("hover", (fx, fy, HOVER_Z), False, 0.6)]
    else:
        phases += [Phase("approach", (fx, fy, HOVER_Z), False, 1.4)]
    phases += [
        Phase("descend", (*grasp, GRASP_Z), False, 0.9),
        Phase("close", (*grasp, GRASP_Z), True, 0.5),
        Phase("lift", (*grasp, CARRY_Z), True, 0.8),
        Phase("carry", (bx, by, CARRY_Z), True, 1.6),
        Phase("lower", (bx, by, PLACE_Z), True, 0.7),
        Phase("open", (bx, by, PLACE_Z), False, 0.4),
        Phase("retreat", (bx, by, CARRY_Z + 0.05), False, 0.7),
    ]
    return [Phase(p.name, p.target, p.closed, p.seconds / speed) for p in phases]


def phase_starts(phases: list[Phase]) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum([p.seconds for p in phases])])


def injection_time(phases: list[Phase], mistake: Mistake | None) -> float | None:
    """Seconds from the start at which the mistake is planted (None without one)."""
    if mistake is None:
        return None
    starts = dict(zip([p.name for p in phases], phase_starts(phases)))
    seconds = {p.name: p.seconds for p in phases}
    if mistake.kind == "miss":
        return float(starts["descend"])
    if mistake.kind == "knock":
        return float(starts["sweep"])
    return float(starts["carry"] + mistake.at * seconds["carry"])


class Executor:
    """Steps the physics of a scene through a script, one video frame at a time."""

    def __init__(self, scene: ArmScene, phases: list[Phase], mistake: Mistake | None, fps: int):
        self.scene, self.phases, self.mistake = scene, phases, mistake
        self.starts = phase_starts(phases)
        self.steps_per_frame = round(1 / (fps * TIME_STEP))
        self.injection = injection_time(phases, mistake)
        self.step = 0
        origin = tuple(scene.client.getLinkState(scene.arm, TOOL_LINK, computeForwardKinematics=True)[4])
        self.targets = [np.asarray(origin if p.target is None else p.target, float) for p in phases]
        self.targets.insert(0, np.asarray(origin, float))  # the tool at the home pose: where it starts

    @property
    def n_frames(self) -> int:
        return int(self.starts[-1] * round(1 / TIME_STEP) // self.steps_per_frame)

    def phase_at(self, seconds: float) -> int:
        return int(min(np.searchsorted(self.starts, seconds, side="right") - 1, len(self.phases) - 1))

    def tool_target(self, seconds: float) -> tuple[np.ndarray, bool]:
        """Where the tool should be at ``seconds`` and whether the gripper is closed."""
        i = self.phase_at(seconds)
        phase = self.phases[i]
        start, end = self.targets[i], self.targets[i + 1]
        s = np.clip((seconds - self.starts[i]) / phase.seconds, 0.0, 1.0)
        s = s * s * (3 - 2 * s)  # smoothstep: start and stop at rest
        return start + (end - start) * s, phase.closed

    def _gripper(self, seconds: float, closed: bool) -> float:
        """The finger target: the script's, unless a slip or release has begun."""
        kind = self.mistake.kind if self.mistake else None
        if kind == "slip" and seconds >= self.injection:
            return SLIP_WIDTH
        if kind == "release" and seconds >= self.injection:
            return OPEN
        return CLOSED if closed else OPEN

    def advance(self) -> str:
        """Simulate one video frame; returns the name of the phase the frame ends in."""
        c, arm = self.scene.client, self.scene.arm
        for _ in range(self.steps_per_frame):
            seconds = self.step * TIME_STEP
            target, closed = self.tool_target(seconds)
            if self.step % IK_EVERY == 0:
                angles = c.calculateInverseKinematics(arm, TOOL_LINK, target.tolist(), DOWN,
                                                      restPoses=[*HOME, OPEN, OPEN], maxNumIterations=40)
                c.setJointMotorControlArray(arm, ARM_JOINTS, c.POSITION_CONTROL, targetPositions=angles[:7],
                                            forces=[ARM_FORCE] * 7)
            width = self._gripper(seconds, closed)
            c.setJointMotorControlArray(arm, FINGERS, c.POSITION_CONTROL, targetPositions=[width, width],
                                        forces=[GRIP_FORCE] * 2)
            c.stepSimulation()
            self.step += 1
        return self.phases[self.phase_at(self.step * TIME_STEP)].name
