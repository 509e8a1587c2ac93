"""TIMID's Lightning module: the training recipe around the network of :mod:`.torch_model`.

Trained with video labels only (MIL BCE + contrastive, :mod:`.loss`); Adam with a
cosine schedule. A video of several crops is scored as the authors' test scores it,
by the sigmoid of its crops' mean logit (:meth:`TIMIDModule.fused_scores`);
validation scores every video as test does, logs the MIL BCE of
those probabilities as ``val/bce`` and the video-level ROC-AUC as ``val/video_auc``
(:meth:`~timid.models.base.MistakeModel.validation_step`); the checkpoint kept
is the one of highest ``val/video_auc``, ties to the lower ``val/bce``
(``select="auc"``), of lowest ``val/bce`` (``select="best"``) or the last epoch
(``select="last"``), never chosen on test. Input features are standardised per
dimension with training-split statistics (:func:`timid.data.feature_statistics`).

One model for several tasks (``multi_task``): the checkpoint holds the prompts of
every task it was trained or is tested on (``prompt_tasks``, buffer
``task_prompts`` ``(K, 2, D_text)``) and each video is read with its own task's pair.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from torch.nn import functional as F

from timid.data import TrainingData, feature_statistics
from timid.errors import TimidError
from timid.models.base import MistakeModel, settings_dict, settings_fields
from timid.models.timid.config import Recipe, TIMIDConfig, TIMIDNetwork, TIMIDSettings, variant_config, variant_recipe
from timid.models.timid.loss import TIMIDLoss, mil_pool
from timid.models.timid.torch_model import TIMID


class TIMIDModule(MistakeModel):
    """TIMID with its loss, optimiser and stored prompts; built from a :class:`TIMIDConfig`."""

    name = "timid"
    learning_type = "weak"
    inputs = "features"
    multi_task = True

    def __init__(self, config: TIMIDConfig | dict, recipe: Recipe | dict | None = None,
                 task: str = "", dataset: str = "", variant: str = "full",
                 feature_meta: dict[str, Any] | None = None, prompt_encoder: str = "",
                 prompts: np.ndarray | None = None,
                 feature_stats: tuple[np.ndarray, np.ndarray] | None = None,
                 prompt_tasks: tuple[str, ...] = (), task_prompts: np.ndarray | None = None) -> None:
        super().__init__()
        config, recipe = settings_dict(TIMIDConfig, config), settings_dict(Recipe, recipe)
        # a one-task model keeps the hparams it always had
        self.save_hyperparameters(ignore=["prompts", "feature_stats", "task_prompts",
                                          *([] if prompt_tasks else ["prompt_tasks"])])
        self.config, self.recipe = TIMIDConfig(**config), Recipe(**recipe)
        self.model = TIMID(self.config)
        self.criterion = TIMIDLoss(self.recipe.contrastive_weight,
                                   sparsity_weight=self.recipe.sparsity_weight)
        self.register_data_buffers(self.config.feature_dim, self.config.text_dim, prompts,
                                   feature_stats)
        self.prompt_tasks = tuple(self.hparams.get("prompt_tasks") or ())
        if self.prompt_tasks:
            shape = (len(self.prompt_tasks), 2, self.config.text_dim)
            table = torch.zeros(shape) if task_prompts is None else torch.as_tensor(
                np.asarray(task_prompts, dtype=np.float32))
            if tuple(table.shape) != shape:
                raise ValueError(f"task_prompts must be {shape}, got {tuple(table.shape)}")
            self.register_buffer("task_prompts", table)
        self.make_validation_metrics()

    @classmethod
    def settings(cls, profile) -> TIMIDSettings:
        return profile.train

    @classmethod
    def from_data(cls, data: TrainingData, settings: TIMIDSettings, variant: str) -> TIMIDModule:
        """The network sizes of ``settings`` go to the :class:`TIMIDConfig` of ``variant``,
        its recipe fields to the :class:`Recipe`; a release variant replaces those the
        authors' code sets (on the data's task: :func:`~.config.variant_recipe`)."""
        network = cls.network_variant(variant)
        config = variant_config(network, TIMIDConfig(data.feature_dim, int(data.prompts.shape[1]),
                                                     **settings_fields(settings, TIMIDNetwork)),
                                data.task)
        recipe = cls.training_recipe(settings, variant, data.task)
        table = data.task_prompts
        return cls(config, recipe, task=data.task, dataset=data.dataset, variant=variant,
                   feature_meta=data.feature_meta,
                   prompt_encoder=data.feature_meta.get("prompt_encoder", ""),
                   prompts=data.prompts, feature_stats=feature_statistics(data.train),
                   prompt_tasks=tuple(table),
                   task_prompts=np.stack(list(table.values())) if table else None)

    @classmethod
    def training_recipe(cls, settings: TIMIDSettings, variant: str, task: str = "") -> Recipe:
        """The :class:`Recipe` fields of ``settings``, a release variant's replaced by the
        authors' (:func:`~.config.variant_recipe`)."""
        return variant_recipe(cls.network_variant(variant), Recipe(**settings_fields(settings, Recipe)),
                              task)

    @classmethod
    def network_variant(cls, variant: str) -> str:
        """The :data:`~timid.models.timid.config.VARIANTS_CONFIG` entry of ``variant``'s network."""
        return variant

    # -- network, steps, optimiser --------------------------------------------------------------
    def prompts_for(self, tasks: list[str] | None) -> torch.Tensor:
        """The prompt pairs of videos of ``tasks``: ``(B, 2, D_text)`` for a model of several
        tasks, the one pair ``(2, D_text)`` of a one-task model (whatever ``tasks`` says)."""
        if not self.prompt_tasks:
            return self.prompts
        unknown = sorted({t for t in tasks or [""] if t not in self.prompt_tasks})
        if unknown:
            raise TimidError(f"this TIMID checkpoint (task {self.task!r}) has prompts for "
                             f"{', '.join(self.prompt_tasks)}; a video of task "
                             f"{unknown[0] or '(none given)'!r} cannot be scored: name its task")
        return self.task_prompts[[self.prompt_tasks.index(t) for t in tasks]]

    def video_prompts(self, task: str) -> torch.Tensor:
        """The prompt pair ``(2, D_text)`` of one video of ``task``."""
        prompts = self.prompts_for([task])
        return prompts[0] if prompts.dim() == 3 else prompts

    def forward(self, features: torch.Tensor, lengths: torch.Tensor,
                prompts: torch.Tensor | None = None, causal: bool = False):
        """Standardise with the training statistics, then TIMID (the stored prompts when
        ``prompts`` is not given; ``causal``: its causal mode)."""
        return self.model(self.standardise(features), lengths,
                          self.prompts if prompts is None else prompts, causal=causal)

    def crop_scores(self, features: torch.Tensor, lengths: torch.Tensor, task: str = "",
                    causal: bool = False) -> torch.Tensor:
        """Each crop's segment logits ``S``, read with the prompts of the video's ``task``.
        ``causal``: TIMID's causal mode, each segment from its past."""
        return self(features, lengths, self.video_prompts(task), causal=causal).logits

    def fused_scores(self, features: torch.Tensor, lengths: torch.Tensor, task: str = "",
                     causal: bool = False) -> torch.Tensor:
        """Segment probabilities ``(T,)``: the sigmoid of the crops' mean logit, as the
        authors' test averages the crops' logits before its sigmoid."""
        return torch.sigmoid(self.crop_scores(features, lengths, task, causal=causal).mean(0))

    def training_step(self, batch: dict[str, Any], batch_idx: int) -> torch.Tensor:
        out = self(batch["features"], batch["lengths"], self.prompts_for(batch.get("tasks")))
        losses = self.criterion(out.logits, out.features, batch["lengths"], batch["labels"])
        return self.log_losses(losses, len(batch["keys"]))

    def validation_bce(self, probabilities: torch.Tensor, lengths: torch.Tensor,
                       labels: torch.Tensor) -> torch.Tensor:
        """BCE of the probabilities pooled by TIMID's MIL rule (:func:`.loss.mil_pool`)."""
        pooled = mil_pool(probabilities, lengths, labels)
        return F.binary_cross_entropy(pooled.clamp(1e-7, 1 - 1e-7), labels.float())

    def configure_optimizers(self):
        return self.adam_cosine(self.parameters(), self.recipe.lr, self.recipe.period)

    def score_causal(self, item) -> np.ndarray:
        return self.score_video(item, causal=True)

    def causal_stream(self, task: str = "") -> TIMIDSegmentStream:
        self.eval()
        return TIMIDSegmentStream(self, self.video_prompts(task))


class TIMIDSegmentStream:
    """``push(vector)``: the next segment's probability from its ``(D,)`` or ``(C, D)``
    features, standardised and its crops fused as :meth:`TIMIDModule.fused_scores` fuses them."""

    def __init__(self, module: TIMIDModule, prompts: torch.Tensor) -> None:
        self.module, self.stream = module, module.model.stream(prompts)

    @torch.no_grad()
    def push(self, vector: np.ndarray) -> float:
        x = torch.as_tensor(np.asarray(vector, dtype=np.float32), device=self.module.device)
        logits = self.stream.push(self.module.standardise(x.reshape(-1, x.shape[-1])))
        return float(torch.sigmoid(logits.mean()))  # the crops' mean logit, as fused_scores

