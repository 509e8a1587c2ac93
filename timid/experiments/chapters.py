"""The grids of the book's experiment chapters, built from the registered models.

Chapters 04 (sim-to-shifted, zero-shot) and 06 (baselines) share one grid: every
registered model, trained on the simulated training split and tested on both
test domains. Chapter 06 adds the models of the paper's Table I on the simulated
robot-arm dataset (:func:`arm`), our stand-in for its Bridge block. Chapter 05
adds TIMID's ablation variants, the ``release`` rows (TIMID and PEL4VAD as the
authors' code runs them, beside their defaults: :func:`releases`) and the
shuffled-time control. A model that cannot
run here (no weights) is not in a grid; it comes back as a *not measured* row with
its reason. Seeds: the profile's ``experiments.seeds`` for the rows a claim of the results
page rests on, its ``experiments.side_seeds`` (the first of them) for the others.
"""

from __future__ import annotations

import pandas as pd

from timid.experiments.grid import Cell, grid
from timid.experiments.shuffle import SUFFIX
from timid.profiles import get_profile

#: TIMID's variants in chapter 05, in display order (each a registered variant).
ABLATIONS = ("full", "semantic_only", "temporal_only", "release", "no_prior", "no_causal")
#: The ablation variants the results page's claims compare (trained with every seed).
CLAIMED_ABLATIONS = ("full", "semantic_only", "temporal_only")


def registered() -> dict[str, tuple[str, ...]]:
    """Every registered model and its variants (the default first)."""
    from timid.models import MODELS

    return {name: spec.variants for name, spec in MODELS.items()}


def unavailable(model: str, profile: str) -> str | None:
    """Why ``model`` cannot be measured on this machine at ``profile``, or ``None`` when it can
    (:meth:`timid.models.base.MistakeModel.unavailable`)."""
    from timid.models import get_model

    cls = get_model(model)
    return cls.unavailable(cls.settings(get_profile(profile)))


def seeds(profile: str) -> list[int]:
    """The seeds of every row a claim rests on."""
    return list(range(get_profile(profile).experiments.seeds))


def side_seeds(profile: str) -> list[int]:
    """The seeds of the rows no claim rests on: the first ``experiments.side_seeds``."""
    chosen = get_profile(profile).experiments
    return list(range(chosen.seeds if chosen.side_seeds is None else chosen.side_seeds))


#: Models shown in the comparison by one variant only (the others are their own ablations;
#: PEL4VAD's ``release`` stands beside its default in chapter 05, :func:`releases`).
MAIN_VARIANT = {"timid": "full", "timid_pseudo": "mixed", "pel4vad": "default"}

#: (model, its default, its variant as the authors' code runs it): chapter 05's release rows.
RELEASES = (("timid", "full", "release"), ("pel4vad", "default", "release"))


def main_variants(model: str, variants: tuple[str, ...]) -> tuple[str, ...]:
    """The rows of a model in the model comparison: TIMID's full model, the normal-only
    TIMID's mixed synthesis, PEL4VAD's default, every variant of the other models."""
    return (MAIN_VARIANT[model],) if model in MAIN_VARIANT else variants


def measurable(pairs, profile: str) -> tuple[list[tuple[str, str]], pd.DataFrame]:
    """``(model, variant)`` pairs split into those this machine measures at ``profile`` and
    the rows not measured (model, variant, reason)."""
    kept, missing = [], []
    for model, variant in pairs:
        reason = unavailable(model, profile)
        if reason:
            missing.append({"model": model, "variant": variant, "reason": reason})
        else:
            kept.append((model, variant))
    return kept, pd.DataFrame(missing, columns=["model", "variant", "reason"])


def comparison(profile: str) -> tuple[list[Cell], pd.DataFrame]:
    """Chapters 04 and 06: the cells of every measurable model, and the rows not measured."""
    tasks = get_profile(profile).dataset.tasks
    pairs, not_measured = measurable([(model, variant) for model, variants in registered().items()
                                      for variant in main_variants(model, variants)], profile)
    return grid([profile], pairs, tasks, seeds(profile)), not_measured


def arm_models() -> list[tuple[str, str]]:
    """The arm block's rows: the models of the paper's Table I (its Bridge block), in
    registry order."""
    from timid.experiments.paper import MODELS, table_i

    quoted = {MODELS[name] for name in table_i()["model"]}
    return [(model, variant) for model, variants in registered().items() for variant in variants
            if (model, variant) in quoted]


def ladder(profile: str) -> list[Cell]:
    """Chapter 09's real-features rung: the comparison's cells of every model that reads
    features."""
    from timid.models import get_model

    cells, _ = comparison(profile)
    return [cell for cell in cells if get_model(cell.model).inputs == "features"]


def perfect_perception(profile: str) -> list[Cell]:
    """Chapter 09's perfect-perception rung: :func:`ladder`'s cells of the side seeds, to be
    run with the ``trace`` backbone."""
    return [cell for cell in ladder(profile) if cell.seed in side_seeds(profile)]


def arm(profile: str) -> tuple[list[Cell], pd.DataFrame]:
    """Chapter 06's third block: the Table I models on the profile's simulated robot-arm
    dataset ``<profile>-arm`` (task ``grasp``, :mod:`timid.sim.arm`), and the rows not measured."""
    from timid.sim.arm.config import dataset_name
    from timid.sim.arm.jobs import TASK

    pairs, not_measured = measurable(arm_models(), profile)
    return grid([dataset_name(profile)], pairs, [TASK], seeds(profile)), not_measured


def ablation_tasks(profile: str) -> tuple[str, ...]:
    chosen = get_profile(profile)
    return chosen.experiments.ablation_tasks or chosen.dataset.tasks


def ablation(profile: str) -> list[Cell]:
    """Chapter 05: TIMID's variants of :data:`ABLATIONS`, those of :data:`CLAIMED_ABLATIONS`
    on every task with every seed (the results page's claims compare them on both tasks), the
    others on the ablation tasks with the side seeds; one the registry lacks is an error."""
    unknown = [v for v in ABLATIONS if v not in registered()["timid"]]
    if unknown:
        raise ValueError(f"ABLATIONS names variants TIMID does not register: {', '.join(unknown)}")
    claimed = get_profile(profile).dataset.tasks, seeds(profile)
    side = ablation_tasks(profile), side_seeds(profile)
    return [cell for variant in ABLATIONS
            for cell in grid([profile], [("timid", variant)],
                             *(claimed if variant in CLAIMED_ABLATIONS else side))]


def releases(profile: str) -> list[Cell]:
    """Chapter 05 and the results page: each model of :data:`RELEASES` by its default and its
    ``release`` variant, on the ablation tasks and the side seeds (the same data and seeds)."""
    pairs = [(model, variant) for model, default, release in RELEASES
             for variant in (default, release)]
    return grid([profile], pairs, ablation_tasks(profile), side_seeds(profile))


def shuffled(profile: str) -> list[Cell]:
    """Chapter 05's control: every measurable model's comparison rows on shuffled time."""
    cells, _ = comparison(profile)
    pairs = list(dict.fromkeys((c.model, c.variant) for c in cells))
    return grid([f"{profile}{SUFFIX}"], pairs, ablation_tasks(profile), side_seeds(profile))


def release(profile: str, data_root=None) -> list[Cell]:
    """Chapter 04: the comparison rows trained on the authors' released features, for each
    task whose release ``timid download`` has put on disk (none when it could not)."""
    from timid.release import release_dir

    tasks = [t for t in get_profile(profile).dataset.tasks
             if (release_dir(data_root) / t).is_dir()]
    cells, _ = comparison(profile)
    pairs = list(dict.fromkeys((c.model, c.variant) for c in cells))
    return [Cell(f"release:{t}", m, v, t, s) for t in tasks for m, v in pairs
            for s in seeds(profile)]
