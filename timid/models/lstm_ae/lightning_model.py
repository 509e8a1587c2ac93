"""The LSTM auto-encoder's Lightning module: one-class training, calibrated reconstruction error.

``learning_type = "one_class"``: the engine gives it the normal training videos
only; it minimises their mean squared reconstruction error (standardised
features, training statistics of those normal videos). Validation looks at the
normal validation videos only (a mistake video is skipped: the model never sees a
mistake label): it logs their mean error as ``val/error``, which chooses the
checkpoint, and refits the :class:`~.torch_model.ErrorCalibration` to their
segment errors at the end of every validation epoch, so each saved checkpoint
carries the calibration of its own weights. A segment's mistake probability is
its calibrated error (crops: errors averaged before the calibration).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from timid.data import TrainingData, feature_statistics
from timid.errors import TimidError
from timid.models.base import MistakeModel, settings_dict, settings_fields
from timid.models.lstm_ae.config import LSTMAEConfig, LSTMAENetwork, LSTMAESettings
from timid.models.lstm_ae.torch_model import ErrorCalibration, LSTMAutoEncoder, reconstruction_error

MONITOR = "val/error"


class LSTMAEModule(MistakeModel):
    """LSTM auto-encoder trained on normal videos; scores are calibrated reconstruction errors."""

    name = "lstm_ae"
    learning_type = "one_class"
    inputs = "features"

    def __init__(self, config: LSTMAEConfig | dict, settings: LSTMAESettings | dict | None = None,
                 task: str = "", dataset: str = "", variant: str = "default",
                 feature_meta: dict[str, Any] | None = None,
                 feature_stats: tuple[np.ndarray, np.ndarray] | None = None) -> None:
        super().__init__()
        config, settings = settings_dict(LSTMAEConfig, config), settings_dict(LSTMAESettings, settings)
        self.save_hyperparameters(ignore=["feature_stats"])
        self.config, self.recipe = LSTMAEConfig(**config), LSTMAESettings(**settings)
        self.model = LSTMAutoEncoder(self.config)
        self.register_data_buffers(self.config.feature_dim, None, None, feature_stats)
        self.register_buffer("calibration", torch.full((2,), float("nan"), dtype=torch.float64))
        self._normal_errors: list[torch.Tensor] = []

    @classmethod
    def settings(cls, profile) -> LSTMAESettings:
        return profile.lstm_ae

    @classmethod
    def from_data(cls, data: TrainingData, settings: LSTMAESettings, variant: str) -> LSTMAEModule:
        config = LSTMAEConfig(data.feature_dim, **settings_fields(settings, LSTMAENetwork))
        return cls(config, settings, task=data.task, dataset=data.dataset, variant=variant,
                   feature_meta=data.feature_meta, feature_stats=feature_statistics(data.train))

    def checkpoint_monitor(self) -> tuple[str, str]:
        return MONITOR, "min"

    def errors(self, features: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
        """Reconstruction error ``(B, T)`` of standardised features; 0 at padded steps."""
        features = self.standardise(features)
        return reconstruction_error(features, self.model(features, lengths), lengths)

    def crop_scores(self, features: torch.Tensor, lengths: torch.Tensor,
                    task: str = "") -> torch.Tensor:
        """Each crop's reconstruction errors; :meth:`calibrate` maps their mean."""
        return self.errors(features, lengths)

    def calibrate(self, scores: torch.Tensor) -> torch.Tensor:
        """The crop-averaged errors as probabilities, by the calibration of the normal validation videos."""
        if torch.isnan(self.calibration).any():
            raise TimidError("this LSTM auto-encoder was never calibrated (no validation epoch "
                             "ran before its checkpoint)")
        mu, sigma = self.calibration.tolist()
        return ErrorCalibration(mu, sigma).probability(scores)

    def training_step(self, batch: dict[str, Any], batch_idx: int) -> torch.Tensor:
        errors = self.errors(batch["features"], batch["lengths"])
        loss = errors.sum() / batch["lengths"].sum()
        return self.log_losses({"loss": loss}, len(batch["keys"]))

    def validation_step(self, batch: dict[str, Any], batch_idx: int) -> None:
        if int(batch["labels"][0]) != 0:
            return
        errors = self.fused_scores(batch["features"], batch["lengths"])
        self._normal_errors.append(errors.detach().cpu())
        self.log(MONITOR, errors.mean(), on_epoch=True, batch_size=1, prog_bar=True,
                 sync_dist=True)

    def on_validation_epoch_end(self) -> None:
        if not self._normal_errors:
            raise TimidError("the validation split holds no normal video to calibrate the "
                             "LSTM auto-encoder's errors on")
        fit = ErrorCalibration.fit(torch.cat(self._normal_errors).numpy())
        self.calibration.copy_(torch.tensor([fit.mu, fit.sigma], dtype=torch.float64))
        self._normal_errors.clear()

    def configure_optimizers(self):
        return torch.optim.Adam(self.parameters(), lr=self.recipe.lr, fused=True)
