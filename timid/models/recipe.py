"""How a features model is trained, apart from its network: one recipe every model's settings compose.

:class:`TrainingRecipe` is what the engine reads of every features model (the optimiser's
learning rate, the epochs, the loader's batch size and longest sequence:
:meth:`timid.models.base.MistakeModel.trainer_arguments` and ``loader_arguments``).
:class:`MILRecipe` adds what the weakly supervised models (TIMID, PEL4VAD) share: a cosine
schedule and the rule that keeps one epoch's checkpoint on validation video labels
(``select``, :data:`timid.models.base.MONITORS`). A model's settings subclass one of them,
redeclaring only the defaults that are its own. No torch here: the profiles and the CLI
read it.
"""

from __future__ import annotations

from dataclasses import dataclass

#: ``select``: ``auc`` the highest validation video ROC-AUC (ties to the lower MIL BCE),
#: ``best`` the lowest validation MIL BCE, ``last`` the last epoch.
SELECTIONS = ("auc", "best", "last")


@dataclass(frozen=True, kw_only=True)
class TrainingRecipe:
    """The optimiser's learning rate, the epochs, and the training loader's sizes (longer
    videos are binned to ``max_seqlen`` segments)."""

    lr: float = 5e-5
    epochs: int = 50
    batch_size: int = 12
    max_seqlen: int = 200

    def __post_init__(self) -> None:
        for name in ("epochs", "batch_size", "max_seqlen"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be at least 1, got {getattr(self, name)}")
        if not self.lr > 0:
            raise ValueError(f"lr must be positive, got {self.lr}")
        network_checks = getattr(super(), "__post_init__", None)
        if network_checks is not None:  # a settings class's network part has checks of its own
            network_checks()


@dataclass(frozen=True, kw_only=True)
class MILRecipe(TrainingRecipe):
    """A weakly supervised model's recipe: the checkpoint rule on validation (``select``, one
    of :data:`SELECTIONS`), the cosine schedule's period in epochs (``None``: ``epochs``), and
    ``restarts``: trainings of other seeds of which the engine keeps the one whose evidence is
    least-flagging of those sufficient for the share ``sufficient`` of the validation mistake
    videos (:func:`timid.engine.kept_restart`; 1: one training), more of them, up to
    ``max_restarts`` (``None``: ``restarts``), while none is sufficient; and ``patience``: a
    training stops once its ``select`` metric has not improved for that many epochs (``None``:
    every epoch is trained; the schedule's period stays the same either way)."""

    select: str = "auc"
    schedule_period: int | None = None
    restarts: int = 1
    max_restarts: int | None = None
    sufficient: float = 0.5
    patience: int | None = None

    def __post_init__(self) -> None:
        if self.select not in SELECTIONS:
            raise ValueError(f"unknown select {self.select!r} (choose from: {', '.join(SELECTIONS)})")
        if self.restarts < 1:
            raise ValueError(f"restarts must be at least 1, got {self.restarts}")
        if self.max_restarts is not None and self.max_restarts < self.restarts:
            raise ValueError(f"max_restarts must be at least restarts ({self.restarts}), "
                             f"got {self.max_restarts}")
        if not 0 < self.sufficient <= 1:
            raise ValueError(f"sufficient must be in (0, 1], got {self.sufficient}")
        if self.patience is not None and self.patience < 1:
            raise ValueError(f"patience must be at least 1, got {self.patience}")
        if self.patience is not None and self.select == "last":
            raise ValueError("patience stops on the select metric: not with select 'last'")
        if self.schedule_period is not None and self.schedule_period < 1:
            raise ValueError(f"schedule_period must be at least 1, got {self.schedule_period}")
        super().__post_init__()

    @property
    def most_restarts(self) -> int:
        """The most trainings a run may take (:attr:`max_restarts`, else :attr:`restarts`)."""
        return self.max_restarts or self.restarts

    @property
    def period(self) -> int:
        """The cosine schedule's period in epochs."""
        return self.schedule_period or self.epochs
