"""The interface every model implements, so that :mod:`timid.engine` trains and scores any of them.

A model is a :class:`MistakeModel` (a LightningModule) that declares what it needs
instead of the engine knowing it:

* ``name``: its registry name (:mod:`timid.models`);
* ``learning_type``: ``"weak"`` (video labels, normal and mistake training videos),
  ``"one_class"`` (the engine gives it the normal training videos only) or
  ``"zero_shot"`` (no training: the engine skips ``fit`` and saves it as built);
  a model whose variants learn differently answers per variant in
  :meth:`variant_learning_type`;
* ``multi_task``: whether it can learn several tasks at once (``timid train --task all``):
  it reads each video's task (``batch["tasks"]``, ``item.task``) and scores it with
  that task's prompts;
* ``inputs``: ``"features"`` (the feature cache; the engine's loaders give padded
  ``features``/``lengths``/``labels`` batches) or ``"frames"`` (the loaders give the
  video items themselves, which carry ``video_path``);
* :meth:`settings`: its section of a :class:`timid.profiles.Profile` (a dataclass
  whose fields the CLI and ``engine.Run.settings`` may replace);
* :meth:`from_data`: build it for a :class:`timid.data.TrainingData` (dimensions,
  prompts, training statistics) and its settings;
* :meth:`trainer_arguments`, :meth:`loader_arguments`, :meth:`checkpoint_monitor`:
  its Trainer overrides, loader sizes and how its checkpoint is chosen on validation;
* :meth:`score_video`: per-segment mistake probabilities ``(T,)`` of one video item;
  :meth:`score_causal` the same from each segment's past and present alone (for
  monitoring; by default the model re-run on every prefix) and :meth:`causal_stream`
  a model's own step-by-step causal mode, when it has one.

The training step, loss and optimiser are the model's own. A features model
that keeps its training ``recipe`` (a :class:`timid.models.recipe.TrainingRecipe`:
``epochs``, ``batch_size``, ``max_seqlen``, and a weakly supervised model's ``select``)
gets the Trainer and loader arguments and the checkpoint choice from it, and shares
one way of scoring: its :meth:`crop_scores` of a video's crops are averaged
(:meth:`fused_scores`), then mapped to probabilities (:meth:`calibrate`) by
:meth:`score_video`; the default :meth:`validation_step` scores a weakly supervised
model's validation videos the same way. The
checkpoint holds what prediction needs: the model name (``checkpoint["timid_model"]``),
and in ``hparams`` the task, dataset, variant and feature metadata; the prompt
features and feature statistics are buffers (:meth:`register_data_buffers`). The
monitor's alarm settings, chosen on validation videos after training
(:mod:`timid.monitor.validation`), are ``checkpoint["timid_alarm"]``, read into
:attr:`MistakeModel.alarm` (``None`` when the checkpoint has none).
"""

from __future__ import annotations

from dataclasses import asdict, fields
from typing import Any, ClassVar

import lightning as L
import numpy as np
import torch

from timid.errors import TimidError

VAL_BCE = "val/bce"  # the default validation's MIL BCE
VAL_AUC = "val/video_auc"  # its video-level ROC-AUC
VAL_RANK = "val/rank"  # VAL_AUC, ties broken by the lower VAL_BCE: what ``select="auc"`` keeps
#: The weight of the (clipped to 1) BCE in VAL_RANK: below one step of the ROC-AUC of any
#: validation split with fewer than 10,000 (mistake, normal) pairs, so the BCE only breaks ties.
RANK_BCE_WEIGHT = 1e-4
#: ``recipe.select`` -> (logged metric, mode) of the checkpoint kept; "last": none.
MONITORS = {"auc": (VAL_RANK, "max"), "best": (VAL_BCE, "min")}
LEARNING_TYPES = ("weak", "one_class", "zero_shot")
INPUTS = ("features", "frames")
CHECKPOINT_KEY = "timid_model"
ALARM_KEY = "timid_alarm"


def settings_dict(cls: type, value: Any = None) -> dict[str, Any]:
    """A model's config or settings as the plain dict its checkpoint's ``hparams`` keep:
    ``value`` a ``cls`` dataclass, a dict of its fields (checked and completed with the
    defaults by building ``cls``) or ``None`` (the defaults)."""
    return asdict(value if isinstance(value, cls) else cls(**(value or {})))


def settings_fields(settings: Any, target: type) -> dict[str, Any]:
    """The fields of the dataclass ``settings`` that the dataclass ``target`` also has."""
    wanted = {f.name for f in fields(target)}
    return {name: value for name, value in asdict(settings).items() if name in wanted}


class MistakeModel(L.LightningModule):
    """Base of every model: the engine's side of the contract (see the module docstring)."""

    name: ClassVar[str] = ""
    learning_type: ClassVar[str] = "weak"
    inputs: ClassVar[str] = "features"
    multi_task: ClassVar[bool] = False
    alarm: dict[str, Any] | None = None  # the checkpoint's alarm settings, when it has them
    recipe: Any = None  # a features model's training recipe (see the module docstring)

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if cls.learning_type not in LEARNING_TYPES:
            raise TypeError(f"{cls.__name__}.learning_type must be one of {LEARNING_TYPES}")
        if cls.inputs not in INPUTS:
            raise TypeError(f"{cls.__name__}.inputs must be one of {INPUTS}")

    # -- building -------------------------------------------------------------------------------
    @classmethod
    def variant_learning_type(cls, variant: str) -> str:
        """How ``variant`` learns (one of :data:`LEARNING_TYPES`): ``learning_type`` by default."""
        return cls.learning_type

    @classmethod
    def unavailable(cls, settings: Any) -> str | None:
        """Why this model cannot be measured on this machine with ``settings`` (say, weights
        or a GPU it needs), or ``None`` when it can: the book shows such a row as not measured."""
        return None

    @classmethod
    def settings(cls, profile) -> Any:
        """This model's settings dataclass in ``profile`` (a :class:`timid.profiles.Profile`)."""
        raise NotImplementedError

    @classmethod
    def from_data(cls, data, settings: Any, variant: str) -> MistakeModel:
        """The model for ``data`` (:class:`timid.data.TrainingData`) with ``settings``."""
        raise NotImplementedError

    @classmethod
    def training_recipe(cls, settings: Any, variant: str, task: str = "") -> Any:
        """The recipe ``variant`` trains with on ``task``, without building the model: the
        settings themselves when they are a :class:`~timid.models.recipe.TrainingRecipe`
        (a variant that sets recipe fields of its own overrides this), else ``None``."""
        from timid.models.recipe import TrainingRecipe

        return settings if isinstance(settings, TrainingRecipe) else None

    # -- what the engine asks -------------------------------------------------------------------
    def trainer_arguments(self) -> dict[str, Any]:
        """Overrides of the Trainer's arguments (e.g. ``max_epochs``, ``gradient_clip_val``):
        the recipe's ``epochs``, if there is a recipe."""
        return {} if self.recipe is None else {"max_epochs": self.recipe.epochs}

    def loader_arguments(self) -> dict[str, Any]:
        """``batch_size`` of the training loader and ``max_seqlen`` (longer videos are binned):
        the recipe's, if there is one."""
        if self.recipe is None:
            return {"batch_size": 1, "max_seqlen": None}
        return {"batch_size": self.recipe.batch_size, "max_seqlen": self.recipe.max_seqlen}

    def checkpoint_monitor(self) -> tuple[str, str] | None:
        """``(logged metric, "min"|"max")`` choosing the kept checkpoint on validation;
        ``None`` keeps the last epoch. By default the recipe's ``select`` (:data:`MONITORS`)."""
        return None if self.recipe is None else MONITORS.get(self.recipe.select)

    @torch.no_grad()
    def score_video(self, item, **options: Any) -> np.ndarray:
        """Mistake probability of each segment ``(T,)`` of one video item, in [0, 1].

        A features model: its crops' :meth:`crop_scores` averaged, then :meth:`calibrate`
        (``options`` go to :meth:`crop_scores`, e.g. TIMID's ``causal``).
        """

        self.eval()
        features, lengths = self.video_crops(item, self.feature_dim)
        return self.calibrate(self.fused_scores(features, lengths, item.task,
                                                **options)).cpu().numpy()

    def score_causal(self, item) -> np.ndarray:
        """Each segment's probability from the segments up to it (what a live monitor can
        know): here :meth:`score_video` of every prefix, keeping its newest segment
        (``T`` runs); a model with a causal mode computes it in one."""
        from timid.data import LoadedVideo

        if self.inputs != "features":
            raise TimidError(f"model {self.name!r} reads frames: no causal scores from features")
        features = np.asarray(item.load_features(), dtype=np.float32)
        return np.array([self.score_video(LoadedVideo(item.key, item.label,
                                                      features[..., :t + 1, :],
                                                      task=item.task))[-1]
                         for t in range(features.shape[-2])])

    def causal_stream(self, task: str = ""):
        """An object whose ``push(vector)`` scores the next segment of a video of ``task`` from
        its ``(D,)`` or ``(C, D)`` features, equal to :meth:`score_causal`; ``None``: no such
        mode."""
        return None

    # -- scoring a features model ---------------------------------------------------------------
    def crop_scores(self, features: torch.Tensor, lengths: torch.Tensor, task: str = "",
                    **options: Any) -> torch.Tensor:
        """Segment scores ``(C, T)`` of one video's crops ``(C, T, D)`` (raw features);
        ``task``: the video's task, which a ``multi_task`` model reads ("" when not known)."""
        raise NotImplementedError

    def fused_scores(self, features: torch.Tensor, lengths: torch.Tensor, task: str = "",
                     **options: Any) -> torch.Tensor:
        """:meth:`crop_scores` averaged over the crops: ``(T,)``, as test and validation fuse them."""
        return self.crop_scores(features, lengths, task, **options).mean(0)

    def calibrate(self, scores: torch.Tensor) -> torch.Tensor:
        """Fused segment scores ``(T,)`` as mistake probabilities: as they are by default."""
        return scores

    def validation_bce(self, probabilities: torch.Tensor, lengths: torch.Tensor,
                       labels: torch.Tensor) -> torch.Tensor:
        """The model's MIL BCE of ``(B, T)`` segment probabilities against the video labels."""
        raise NotImplementedError

    def make_validation_metrics(self) -> None:
        """The metrics of the default :meth:`validation_step` (call it in ``__init__``)."""
        from torchmetrics import MeanMetric
        from torchmetrics.classification import BinaryAUROC

        self.val_bce, self.val_auc = MeanMetric(), BinaryAUROC()

    def validation_step(self, batch: dict[str, Any], batch_idx: int) -> None:
        """A weakly supervised features model's validation of one video, scored as test scores
        it (:meth:`fused_scores`): logs the mean of its :meth:`validation_bce` as ``val/bce``
        and the video-level ROC-AUC of the highest segment probability as ``val/video_auc``
        (the metrics of :meth:`make_validation_metrics`)."""
        task = (batch.get("tasks") or [""])[0]
        probabilities = self.fused_scores(batch["features"], batch["lengths"], task)[None]
        self.val_bce.update(self.validation_bce(probabilities, batch["lengths"][:1], batch["labels"]))
        self.log(VAL_BCE, self.val_bce, on_epoch=True, batch_size=1, prog_bar=True)
        self.val_auc.update(probabilities.amax(1), batch["labels"])
        self.log(VAL_AUC, self.val_auc, on_epoch=True, batch_size=1)

    def on_validation_epoch_end(self) -> None:
        """Logs ``val/rank`` (:data:`VAL_RANK`) from the epoch's ROC-AUC and BCE."""
        if getattr(self, "val_auc", None) is not None and self.val_bce.update_count:
            rank = self.val_auc.compute() - RANK_BCE_WEIGHT * self.val_bce.compute().clamp(max=1.0)
            self.log(VAL_RANK, rank, batch_size=1)

    # -- shared helpers -------------------------------------------------------------------------
    @property
    def task(self) -> str:
        return self.hparams.task

    @property
    def feature_meta(self) -> dict[str, Any]:
        return dict(self.hparams.get("feature_meta") or {})

    def register_data_buffers(self, feature_dim: int, text_dim: int | None,
                              prompts: np.ndarray | None,
                              feature_stats: tuple[np.ndarray, np.ndarray] | None) -> None:
        """Buffers ``prompts`` ``(2, text_dim)`` and ``feature_mean``/``feature_std`` ``(D,)``.

        Zeros and ones when not given: a checkpoint restores the trained values.
        """
        if text_dim is not None:
            initial = torch.zeros(2, text_dim) if prompts is None else torch.as_tensor(
                np.asarray(prompts, dtype=np.float32))
            if initial.shape != (2, text_dim):
                raise ValueError(f"prompts must be (2, {text_dim}), got {tuple(initial.shape)}")
            self.register_buffer("prompts", initial)
        mean, std = (np.zeros(feature_dim), np.ones(feature_dim)) if feature_stats is None \
            else feature_stats
        self.register_buffer("feature_mean", torch.as_tensor(np.asarray(mean, dtype=np.float32)))
        self.register_buffer("feature_std", torch.as_tensor(np.asarray(std, dtype=np.float32)))

    @property
    def feature_dim(self) -> int:
        """``D`` of the features the model reads (the size of its ``feature_mean`` buffer)."""
        return int(self.feature_mean.shape[0])

    def standardise(self, features: torch.Tensor) -> torch.Tensor:
        """``(x - mean) / std`` with the training-split statistics."""
        return (features - self.feature_mean) / self.feature_std

    def video_features(self, item, dim: int) -> torch.Tensor:
        """An item's ``(C, T, D)`` features on this model's device; another ``D`` is an error."""
        features = torch.as_tensor(np.asarray(item.load_features(), dtype=np.float32))
        if features.dim() == 2:
            features = features[None]
        if features.dim() != 3 or features.shape[-1] != dim:
            raise TimidError(f"video {item.key}: features of shape {tuple(features.shape)} do "
                             f"not fit this {self.name} checkpoint, which expects dimension {dim}")
        return features.to(self.device)

    def video_crops(self, item, dim: int) -> tuple[torch.Tensor, torch.Tensor]:
        """:meth:`video_features` as a batch of its crops: ``(C, T, D)`` and lengths ``(C,)``."""
        features = self.video_features(item, dim)
        return features, torch.full((features.shape[0],), features.shape[1], device=self.device)

    def log_losses(self, losses: dict[str, torch.Tensor], batch_size: int) -> torch.Tensor:
        """Log each term as ``train/<name>``, per epoch (``loss`` on the progress bar); ``losses["loss"]``."""
        for name, value in losses.items():
            self.log(f"train/{name}", value, on_step=False, on_epoch=True, batch_size=batch_size,
                     prog_bar=name == "loss", sync_dist=True)
        return losses["loss"]

    @staticmethod
    def adam_cosine(parameters, lr: float, period: int) -> dict[str, Any]:
        """Adam at ``lr`` (fused: one kernel per step instead of several per tensor), cosine
        schedule of ``period`` epochs, stepped each epoch (a Lightning optimiser config):
        ``lr_e = lr (1 + cos(pi e / period)) / 2``."""
        optimizer = torch.optim.Adam(parameters, lr=lr, fused=True)
        schedule = torch.optim.lr_scheduler.CosineAnnealingLR(optimizer, T_max=max(1, period))
        return {"optimizer": optimizer, "lr_scheduler": schedule}

    def on_save_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        checkpoint[CHECKPOINT_KEY] = self.name
        if self.alarm is not None:
            checkpoint[ALARM_KEY] = self.alarm

    def on_load_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        self.alarm = checkpoint.get(ALARM_KEY)
