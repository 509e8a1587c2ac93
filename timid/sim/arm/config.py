"""An arm dataset's name and the checks of its :class:`timid.sim.config.ArmConfig` (its sizes per profile).

The dataset of profile ``P`` is called ``P-arm``. Its episodes come in two
classes, clean executions and executions with one planted mistake, the
mistakes taking the kinds of :data:`timid.sim.arm.script.MISTAKES` in turn.
"""

from __future__ import annotations

from timid.errors import TimidError
from timid.sim.arm.cameras import ARM_VIEWS
from timid.sim.arm.scene import TIME_STEP
from timid.sim.arm.script import MISTAKES
from timid.sim.config import ArmConfig
from timid.sim.episodes import check_splits_and_workers

SUFFIX = "-arm"


def dataset_name(profile: str) -> str:
    return f"{profile}{SUFFIX}"


def _fail(field: str, problem: str) -> None:
    raise TimidError(f"arm.{field}: {problem}")


def class_counts(config: ArmConfig) -> tuple[int, int]:
    """(clean, mistake) episodes."""
    mistakes = round(config.mistake_share * config.episodes)
    return config.episodes - mistakes, mistakes


def check_config(config: ArmConfig) -> None:
    """Raise a one-line :class:`TimidError` naming the first bad field of ``config``."""
    if not isinstance(config.episodes, int) or isinstance(config.episodes, bool) or config.episodes < 6:
        _fail("episodes", f"must be a whole number >= 6 (3 per class fill train, val and test), "
                          f"got {config.episodes!r}")
    if not 0 < config.mistake_share < 1:
        _fail("mistake_share", f"must be in (0, 1), got {config.mistake_share!r}")
    if min(class_counts(config)) < 3:
        _fail("mistake_share", f"leaves fewer than 3 episodes in a class of {config.episodes}")
    if not config.mistakes or any(kind not in MISTAKES for kind in config.mistakes):
        _fail("mistakes", f"must name kinds from {', '.join(MISTAKES)}, got {list(config.mistakes)}")
    if not config.views or any(view not in ARM_VIEWS for view in config.views) \
            or len(set(config.views)) != len(config.views):
        _fail("views", f"must name distinct views from {', '.join(ARM_VIEWS)}, got {list(config.views)}")
    if not isinstance(config.image_size, int) or config.image_size < 16:
        _fail("image_size", f"must be a whole number of at least 16 pixels, got {config.image_size!r}")
    physics_hz = round(1 / TIME_STEP)
    if not isinstance(config.fps, int) or config.fps < 1 or physics_hz % config.fps:
        _fail("fps", f"must divide the {physics_hz} Hz physics, got {config.fps!r}")
    low, high = config.speed
    if not 0 < low <= high <= 3:
        _fail("speed", f"must be (low, high) with 0 < low <= high <= 3, got {config.speed!r}")
    check_splits_and_workers(config, "arm")
