"""Models as plug-ins: a registry by name, read by :mod:`timid.engine` and the CLI.

Each model lives in its own sub-package (``timid/models/<name>/``: the network in
``torch_model.py`` beside its Lightning module in ``lightning_model.py``) and is
registered here with :func:`register`: its name, where its module class lives
(``"package.module:Class"``, imported only when the model is used, so that
``timid --help`` does not load torch) and its variants (the first is the
default). The class subclasses :class:`timid.models.base.MistakeModel`.

To add a model: write ``timid/models/<name>/``, then one ``register(...)`` line
below.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import TYPE_CHECKING

from timid.errors import TimidError
from timid.models.pel4vad.config import VARIANTS as PEL4VAD_VARIANTS
from timid.models.qwen_vl.config import VARIANTS as QWEN_VARIANTS
from timid.models.timid.config import VARIANTS as TIMID_VARIANTS
from timid.models.timid_pseudo.config import VARIANTS as PSEUDO_VARIANTS

if TYPE_CHECKING:
    from timid.models.base import MistakeModel


@dataclass(frozen=True)
class ModelSpec:
    """A registered model: its name, ``"module:Class"`` target and variants (default first)."""

    name: str
    target: str
    variants: tuple[str, ...] = ("default",)
    summary: str = ""


MODELS: dict[str, ModelSpec] = {}


def register(name: str, target: str, variants: tuple[str, ...] = ("default",),
             summary: str = "") -> ModelSpec:
    """Add a model to :data:`MODELS`; a name registered twice is an error."""
    if name in MODELS:
        raise ValueError(f"model {name!r} is already registered ({MODELS[name].target})")
    if not variants:
        raise ValueError(f"model {name!r}: at least one variant is needed")
    MODELS[name] = spec = ModelSpec(name, target, tuple(variants), summary)
    return spec


def get_spec(name: str) -> ModelSpec:
    """The registered model called ``name``; an unknown name lists the registered ones."""
    try:
        return MODELS[name]
    except KeyError:
        raise TimidError(f"unknown model {name!r} (choose from: {', '.join(MODELS)})") from None


def get_model(name: str) -> type[MistakeModel]:
    """The Lightning module class of the model called ``name`` (imported on first use)."""
    spec = get_spec(name)
    module, _, attribute = spec.target.partition(":")
    cls = getattr(importlib.import_module(module), attribute)
    if cls.name != name:
        raise TypeError(f"{spec.target} declares name {cls.name!r}, registered as {name!r}")
    return cls


def all_variants() -> tuple[str, ...]:
    """Every variant name of every registered model, in registration order, once each."""
    return tuple(dict.fromkeys(v for spec in MODELS.values() for v in spec.variants))


register("timid", "timid.models.timid.lightning_model:TIMIDModule", TIMID_VARIANTS,
         "TIMID (the paper's model), weakly supervised with video labels")
register("lstm_ae", "timid.models.lstm_ae.lightning_model:LSTMAEModule",
         summary="LSTM auto-encoder (the paper's baseline i), one-class: normal videos only")
register("pel4vad", "timid.models.pel4vad.lightning_model:PEL4VADModule", PEL4VAD_VARIANTS,
         summary="PEL4VAD (Pu et al. 2024, baseline iv), weakly supervised with video labels")
register("qwen2_5_vl", "timid.models.qwen_vl.lightning_model:QwenVLModule", QWEN_VARIANTS,
         "Qwen2.5-VL (baselines ii, iii): zero-shot, or LoRA-fine-tuned on video labels")
register("timid_pseudo", "timid.models.timid_pseudo.lightning_model:PseudoMistakeModule",
         PSEUDO_VARIANTS, "TIMID from normal videos only: mistakes synthesised from them by "
         "re-ordering or overlapping segments")
