"""The simulation's settings, one class a dataset: the robots' (:class:`DatasetConfig`) and the
robot arm's (:class:`ArmConfig`). A profile (:mod:`timid.profiles`) holds one of each; their
checks live with the code that knows the names and limits (:mod:`timid.sim.episodes`,
:mod:`timid.sim.arm.config`).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class DatasetConfig:
    """The robots' dataset: tasks, layouts, executions, cameras, timing and split; checked by
    :func:`timid.sim.episodes.check_config`."""

    tasks: tuple[str, ...] = ("mutex", "ordering")
    layouts: int = 3
    # executions per (layout, task), or one count per task; pairs of one normal and one mistake
    plans_per_layout_task: int | tuple[int, ...] = 26
    robots: int = 3
    views: tuple[str, ...] = ("top", "side_a", "side_b")
    image_size: int = 224
    fps: int = 10
    episode_seconds: float = 22.0  # mean episode length
    length_jitter: float = 0.2  # episode lengths are uniform in episode_seconds * (1 +- length_jitter)
    shifted_per_task: int = 4  # shifted-domain executions per task (half normal, half mistake)
    test_fraction: float = 0.3  # 0.3 of 39 executions per class: 24 test executions per task
    val_fraction: float = 0.2  # of the training executions
    workers: int = 2


@dataclass(frozen=True)
class ArmConfig:
    """The robot-arm dataset ``<profile>-arm`` (:mod:`timid.sim.arm`): episodes, look and split.

    Names are checked against the arm package (:func:`timid.sim.arm.config.check_config`, with its sizes):
    ``mistakes`` from :data:`timid.sim.arm.script.MISTAKES`, ``views`` from
    :data:`timid.sim.arm.cameras.ARM_VIEWS`.
    """

    episodes: int = 200
    mistake_share: float = 0.5  # episodes with a planted mistake
    mistakes: tuple[str, ...] = ("miss", "knock", "slip", "release")  # taken in turn by the mistake episodes
    views: tuple[str, ...] = ("front", "left", "right")
    image_size: int = 160
    fps: int = 10  # must divide the 240 Hz physics
    speed: tuple[float, float] = (0.8, 1.25)  # the arm's speed factor is uniform in this range
    test_fraction: float = 0.2
    val_fraction: float = 0.2  # of the training episodes
    workers: int = 2
