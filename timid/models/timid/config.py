"""TIMID's network configuration, its named variants and its settings (no torch here: the CLI reads it).

:class:`TIMIDConfig` is every size and switch of the network; a profile sets the
sizes of :class:`TIMIDNetwork` and the training :class:`Recipe` through
:class:`TIMIDSettings`, which is made of those two. The paper's text
gives the defaults; the switches below follow the authors' public code
(``src/model.py``, ``src/modules.py``, ``src/layers.py``, ``main.py``) where it
differs from the text, and the ``release`` variants set them all (:data:`RELEASE`):

* ``context_norm``: power normalisation ``sign(c) sqrt(|c|)`` of the fused attention
  context, then an L2 normalisation of each channel over the valid steps (their
  ``F.normalize`` of a ``(B, T, C)`` tensor, ``dim=1``: over time);
* ``cross_dim`` 512: the width of the semantic cross-attention (the CLIP text size);
* ``prior_sign`` -1: their distance prior ``exp(-|gamma d^2 - beta|)`` (the text has ``+ beta``);
* ``joint_norm``: the semantic block's ``Z_sem`` normalised by one LayerNorm over time
  and channels together (no affine parameters, over the valid steps) instead of a
  per-step LayerNorm; the temporal block keeps its per-step LayerNorm either way;
* ``output_gelu``: GELU and dropout after the temporal block's second projection too;
* ``extra_dropout`` off: dropout only inside the point-wise projection, none on the
  attention weights, the merged context or the semantic context;
* ``init`` ``"xavier"``: Xavier-uniform weights in the layers their model builds before
  its ``apply(weight_init)`` call, the temporal block and the temporal-only causal head;
  every bias, the semantic block, the classifier of the full model and the linear map
  of the semantic-only one keep PyTorch's default initialisation;
* ``head_kernel`` 3 (their ``t_step``): the temporal-only classifier is a causal
  ``Conv1d`` over the last 3 steps instead of a per-step linear layer;
* ``dropout`` 0.2, and in the recipe (:data:`RELEASE_RECIPE`) lr 5e-5, batches of 12
  and a cosine schedule of period 60 epochs (their ``T_max=60`` for a 50-epoch run).

A release variant trains with these values whatever the profile or an override says
(``epochs`` stays the profile's).

On the Bridge benchmark (``release:bridge``) and on its stand-in here, the simulated
arm's ``grasp``, their configuration has ``bias`` (our ``beta``) 0.1 and a contrastive
weight of 1.2 (:data:`BRIDGE`); the release variants take those there.

Two switches serve the book's ablations (chapter 05), not the release: ``prior`` off
drops the distance prior from the attention energies (``E = QK^T / sqrt(d_k)``), and
``causal`` off keeps only the global attention stream (no causal stream, no ``alpha``
mix).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from timid.models.recipe import MILRecipe

BLOCKS = ("full", "semantic_only", "temporal_only")
INITS = ("default", "xavier")


@dataclass(frozen=True, kw_only=True)
class TIMIDNetwork:
    """The sizes of a TIMID network that a profile sets."""

    hidden_dim: int = 128
    out_dim: int = 300
    heads: int = 1
    dropout: float = 0.2
    gamma: float = 0.08
    beta: float = 0.2


@dataclass(frozen=True)
class TIMIDConfig(TIMIDNetwork):
    """One TIMID network: the data's sizes, which blocks it has, the release switches and
    the profile's sizes (:class:`TIMIDNetwork`, keyword-only)."""

    feature_dim: int
    text_dim: int
    blocks: str = "full"
    cross_dim: int | None = None  # None: hidden_dim
    context_norm: bool = False
    prior_sign: int = 1
    prior: bool = True  # the distance prior G in the temporal attention energies
    causal: bool = True  # the causal (lower-triangular) attention stream beside the global one
    joint_norm: bool = False
    output_gelu: bool = False
    extra_dropout: bool = True
    init: str = "default"
    head_kernel: int = 0  # temporal-only head: 0 a linear layer, k > 0 a causal Conv1d of width k

    def __post_init__(self) -> None:
        if self.blocks not in BLOCKS:
            raise ValueError(f"unknown blocks {self.blocks!r} (choose from: {', '.join(BLOCKS)})")
        if self.init not in INITS:
            raise ValueError(f"unknown init {self.init!r} (choose from: {', '.join(INITS)})")
        if self.prior_sign not in (1, -1):
            raise ValueError(f"prior_sign must be 1 or -1, got {self.prior_sign}")
        if self.hidden_dim % self.heads:
            raise ValueError(f"hidden_dim {self.hidden_dim} is not divisible by heads {self.heads}")

    @property
    def cross_width(self) -> int:
        return self.cross_dim or self.hidden_dim


@dataclass(frozen=True, kw_only=True)
class Recipe(MILRecipe):
    """How TIMID is trained (apart from the network): the shared :class:`MILRecipe` (optimiser,
    loaders, checkpoint rule, schedule) and the weights of its loss's terms.

    ``select`` defaults to ``auc`` because the lowest validation BCE (``best``) can be an
    untrained network's: on the default dataset it kept epoch 0 of one seed (mutex, test F1 1.9).

    ``sparsity_weight``: the weight of a sparsity prior on the mistake videos' segment
    probabilities (:func:`timid.models.timid.loss.sparsity`); 0, the paper's loss.
    """

    contrastive_weight: float = 1.0
    sparsity_weight: float = 0.0


@dataclass(frozen=True)
class TIMIDSettings(Recipe, TIMIDNetwork):
    """TIMID's section of a profile: the variant, the network's sizes and the recipe;
    the sizes and recipe default to the authors' release but for the cosine schedule,
    whose period is the number of epochs (theirs: :data:`RELEASE_RECIPE`)."""

    variant: str = "full"


#: What the authors' public code does where it differs from the paper's text: the network.
RELEASE = dict(cross_dim=512, context_norm=True, prior_sign=-1, joint_norm=True, output_gelu=True,
               extra_dropout=False, init="xavier", head_kernel=3, dropout=0.2)
#: ... and the recipe of their training script: its loss (contrastive weight 1, their robot
#: benchmarks' lamda) and one training a run, whatever the profile's recipe says.
RELEASE_RECIPE = dict(lr=5e-5, batch_size=12, schedule_period=60, contrastive_weight=1.0,
                      sparsity_weight=0.0, restarts=1, max_restarts=None, patience=None)
#: Their Bridge configuration where it differs from their robot benchmarks': (network, recipe).
BRIDGE = ({"beta": 0.1}, {"contrastive_weight": 1.2})
#: The tasks of the Bridge benchmark: the release's, and the simulated arm that stands in for it.
BRIDGE_TASKS = ("bridge", "grasp")

#: Variant name -> the config fields it sets (the paper's model, its two ablations, each of
#: them as in the authors' release, and the book's two switches of the temporal block).
VARIANTS_CONFIG: dict[str, dict] = {
    "full": {},
    "semantic_only": {"blocks": "semantic_only"},
    "temporal_only": {"blocks": "temporal_only"},
    "release": RELEASE,
    "release_semantic_only": RELEASE | {"blocks": "semantic_only"},
    "release_temporal_only": RELEASE | {"blocks": "temporal_only"},
    "no_prior": {"prior": False},
    "no_causal": {"causal": False},
}
VARIANTS = tuple(VARIANTS_CONFIG)


def is_release(variant: str) -> bool:
    """Whether ``variant`` is one of the authors' release (:data:`RELEASE`)."""
    return variant.startswith("release")


def variant_config(variant: str, config: TIMIDConfig, task: str = "") -> TIMIDConfig:
    """``config`` with the fields of ``variant`` set (a release variant on a Bridge task:
    :data:`BRIDGE`'s too)."""
    if variant not in VARIANTS_CONFIG:
        raise ValueError(f"unknown variant {variant!r} (choose from: {', '.join(VARIANTS)})")
    bridge = BRIDGE[0] if is_release(variant) and task in BRIDGE_TASKS else {}
    return replace(config, **VARIANTS_CONFIG[variant] | bridge)


def variant_recipe(variant: str, recipe: Recipe, task: str = "") -> Recipe:
    """``recipe`` as ``variant`` trains: a release variant's :data:`RELEASE_RECIPE` (and
    :data:`BRIDGE`'s on a Bridge task), the others' unchanged."""
    if not is_release(variant):
        return recipe
    return replace(recipe, **RELEASE_RECIPE | (BRIDGE[1] if task in BRIDGE_TASKS else {}))
