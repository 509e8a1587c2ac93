"""PEL4VAD's Lightning module: weak supervision with the MIL BCE and the prompt KL term.

Trained like TIMID (video labels only, the same standardised features and
prompt features, so "in the same conditions as ours"): loss
``L = L_mil + lamda * L_kl`` (:func:`~.torch_model.mil_bce`,
:func:`~.torch_model.prompt_alignment_loss`), Adam with a cosine schedule.
Validation logs the MIL BCE of the crop-averaged probabilities as ``val/bce``
and the video-level ROC-AUC, which choose the checkpoint as TIMID's do (``select``);
test-time scores are the crop-averaged probabilities (the release's test averages
its crops' sigmoid outputs), smoothed as configured (:func:`~.torch_model.smooth_scores`;
the release smooths at inference, the ``release`` variant not at all). Variants:
:func:`~.config.variant_settings`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from timid.data import TrainingData, feature_statistics
from timid.models.base import MistakeModel, settings_dict, settings_fields
from timid.models.pel4vad.config import PEL4VADConfig, PEL4VADNetwork, PEL4VADSettings, variant_settings
from timid.models.pel4vad.torch_model import PEL4VAD, mil_bce, prompt_alignment_loss, smooth_scores


class PEL4VADModule(MistakeModel):
    """PEL4VAD with its two losses, optimiser and stored prompt features."""

    name = "pel4vad"
    learning_type = "weak"
    inputs = "features"

    def __init__(self, config: PEL4VADConfig | dict, settings: PEL4VADSettings | dict | None = None,
                 task: str = "", dataset: str = "", variant: str = "default",
                 feature_meta: dict[str, Any] | None = None, prompts: np.ndarray | None = None,
                 feature_stats: tuple[np.ndarray, np.ndarray] | None = None) -> None:
        super().__init__()
        config, settings = settings_dict(PEL4VADConfig, config), settings_dict(PEL4VADSettings, settings)
        self.save_hyperparameters(ignore=["prompts", "feature_stats"])
        self.config, self.recipe = PEL4VADConfig(**config), PEL4VADSettings(**settings)
        self.model = PEL4VAD(self.config)
        self.register_data_buffers(self.config.feature_dim, self.config.text_dim, prompts,
                                   feature_stats)
        self.make_validation_metrics()

    @classmethod
    def settings(cls, profile) -> PEL4VADSettings:
        return profile.pel4vad

    @classmethod
    def training_recipe(cls, settings: PEL4VADSettings, variant: str,
                        task: str = "") -> PEL4VADSettings:
        """``settings`` as ``variant`` trains (:func:`~.config.variant_settings`): the recipe
        and the network in one settings class."""
        return variant_settings(variant, settings, task)

    @classmethod
    def from_data(cls, data: TrainingData, settings: PEL4VADSettings,
                  variant: str) -> PEL4VADModule:
        settings = cls.training_recipe(settings, variant, data.task)
        config = PEL4VADConfig(data.feature_dim, int(data.prompts.shape[1]),
                               **settings_fields(settings, PEL4VADNetwork))
        return cls(config, settings, task=data.task, dataset=data.dataset, variant=variant,
                   feature_meta=data.feature_meta, prompts=data.prompts,
                   feature_stats=feature_statistics(data.train))

    def forward(self, features: torch.Tensor, lengths: torch.Tensor):
        return self.model(self.standardise(features), lengths)

    def crop_scores(self, features: torch.Tensor, lengths: torch.Tensor,
                    task: str = "") -> torch.Tensor:
        """Each crop's segment probabilities."""
        return self(features, lengths).probabilities

    def calibrate(self, scores: torch.Tensor) -> torch.Tensor:
        """The crop-averaged probabilities smoothed as configured (:func:`.torch_model.smooth_scores`)."""
        return smooth_scores(scores, self.config.kappa, self.config.smoothing)

    def training_step(self, batch: dict[str, Any], batch_idx: int) -> torch.Tensor:
        lengths, labels = batch["lengths"], batch["labels"]
        out = self(batch["features"], lengths)
        mil = mil_bce(out.probabilities, lengths, labels)
        kl = prompt_alignment_loss(self.model, out, lengths, labels, self.prompts)
        loss = mil + self.recipe.alignment_weight * kl
        return self.log_losses({"loss": loss, "mil": mil, "kl": kl}, len(batch["keys"]))

    def validation_bce(self, probabilities: torch.Tensor, lengths: torch.Tensor,
                       labels: torch.Tensor) -> torch.Tensor:
        return mil_bce(probabilities, lengths, labels)

    def configure_optimizers(self):
        return self.adam_cosine(self.parameters(), self.recipe.lr, self.recipe.period)
