"""PEL4VAD's network configuration, settings and variants (no torch here: the profiles and the CLI read it).

Defaults are the release's for UCF-Crime (Pu et al., 2024): see
:mod:`timid.models.pel4vad.torch_model` for what each field does. Variants:
``default``, and ``release``, PEL4VAD as the TIMID authors ran it on their robot
benchmarks (their ``model_mode`` 4, the settings of their ``configs.py``:
:data:`RELEASE`, and on the Bridge benchmark :data:`BRIDGE`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from timid.models.recipe import MILRecipe
from timid.models.timid.config import BRIDGE_TASKS

SMOOTHING = ("none", "slide", "fixed")
VARIANTS = ("default", "release")
#: The release variant: TIMID's authors' PEL4VAD settings (network and recipe) on their robot
#: benchmarks; no smoothing at test time (their ``smooth = 'None'``).
RELEASE = dict(window=9, gamma=0.08, bias=0.2, power_norm=True, kernel=3, dropout=0.2,
               temperature=0.005, smoothing="none", lr=5e-5, batch_size=12, alignment_weight=1.0)
#: ... and on the Bridge benchmark (and its stand-in here, :data:`~timid.models.timid.config.BRIDGE_TASKS`).
BRIDGE = dict(window=8, bias=0.1, alignment_weight=1.2)


@dataclass(frozen=True, kw_only=True)
class PEL4VADNetwork:
    """Sizes and switches of a PEL4VAD network that a profile sets (release defaults for UCF-Crime)."""

    hidden_dim: int = 128
    out_dim: int = 300
    heads: int = 1
    window: int = 9
    gamma: float = 0.6
    bias: float = 0.2
    power_norm: bool = True
    kernel: int = 9
    dropout: float = 0.1
    temperature: float = 0.09
    smoothing: str = "slide"
    kappa: int = 7

    def __post_init__(self) -> None:
        if self.hidden_dim % self.heads:
            raise ValueError(f"hidden_dim {self.hidden_dim} is not divisible by heads {self.heads}")
        if self.smoothing not in SMOOTHING:
            raise ValueError(f"unknown smoothing {self.smoothing!r} "
                             f"(choose from: {', '.join(SMOOTHING)})")
        if self.smoothing != "none" and self.kappa < 2:
            raise ValueError(f"smoothing needs kappa >= 2, got {self.kappa}")
        if self.kernel < 1 or self.window < 1:
            raise ValueError(f"kernel and window must be >= 1, got {self.kernel}, {self.window}")


@dataclass(frozen=True)
class PEL4VADConfig(PEL4VADNetwork):
    """One PEL4VAD network: the data's sizes and the :class:`PEL4VADNetwork` fields (keyword-only)."""

    feature_dim: int
    text_dim: int


@dataclass(frozen=True, kw_only=True)
class PEL4VADSettings(MILRecipe, PEL4VADNetwork):
    """PEL4VAD's section of a profile: the :class:`PEL4VADNetwork` fields and the recipe
    (:class:`~timid.models.recipe.MILRecipe` with the release's defaults and the weight of
    the alignment term).

    Recipe as released: Adam at 5e-4, 50 epochs, a cosine schedule of period 60 epochs
    (``T_max=60``), batches of 128 (crop files, each a sample of its own there) binned to
    at most 200 segments, KL weight (``lamda``) 1. The release keeps the epoch of best
    test AUC; here the checkpoint is chosen on validation as TIMID's is (``select``: ``"auc"``
    the highest video ROC-AUC, ties to the lower MIL BCE; ``"best"`` the lowest MIL BCE;
    ``"last"``), never on test.
    """

    lr: float = 5e-4
    batch_size: int = 128
    schedule_period: int | None = 60
    alignment_weight: float = 1.0


def variant_settings(variant: str, settings: PEL4VADSettings, task: str = "") -> PEL4VADSettings:
    """``settings`` as ``variant`` trains on ``task``: ``release`` sets :data:`RELEASE` (and
    :data:`BRIDGE` on a Bridge task) whatever the profile or an override says, ``default``
    keeps them."""
    if variant not in VARIANTS:
        raise ValueError(f"unknown variant {variant!r} (choose from: {', '.join(VARIANTS)})")
    if variant == "default":
        return settings
    return replace(settings, **RELEASE | (BRIDGE if task in BRIDGE_TASKS else {}))
