"""The LSTM auto-encoder's network configuration and settings (no torch here: the CLI reads it)."""

from __future__ import annotations

from dataclasses import dataclass

from timid.models.recipe import TrainingRecipe


@dataclass(frozen=True, kw_only=True)
class LSTMAENetwork:
    """Sizes of an LSTM auto-encoder that a profile sets."""

    hidden_dim: int = 128
    latent_dim: int = 64
    layers: int = 1


@dataclass(frozen=True)
class LSTMAEConfig(LSTMAENetwork):
    """One LSTM auto-encoder: the feature size and the :class:`LSTMAENetwork` fields (keyword-only)."""

    feature_dim: int


@dataclass(frozen=True, kw_only=True)
class LSTMAESettings(TrainingRecipe, LSTMAENetwork):
    """The LSTM auto-encoder's section of a profile: the :class:`LSTMAENetwork` sizes and the
    recipe (:class:`~timid.models.recipe.TrainingRecipe`).

    The paper gives none; these are ours: one LSTM layer of 128 units each way, a
    64-d code, Adam at 1e-3 on the mean squared reconstruction error of the normal
    training videos, the checkpoint of lowest error on the normal validation videos.
    """

    lr: float = 1e-3
    batch_size: int = 16
