"""Chapter 08, one model for many rules: its grid, its tables and the video that two rules judge apart.

The grid (each cell a training run of :mod:`timid.experiments.grid`, so finished cells
are read back and chapters share runs):

* **per task**: TIMID trained and tested on each task alone (the cells of chapter 06);
* **together**: one TIMID for every task (task key ``all``, :mod:`timid.tasksets`), each
  video with its own prompts, tested per task and overall;
* **unseen**: leave-one-task-out (``all-but-<task>``), tested on the held-out task given
  only its prompts (on a dataset of two tasks the other task's per-task weights, which are
  what it would learn: :func:`timid.experiments.grid.twin_cell`);
* **normal only**: the models that never see a mistake video, the LSTM auto-encoder and
  TIMID from pseudo-mistakes (the synthesis variants of the profile's
  ``experiments.synthesis``), beside weakly supervised TIMID.

Every number is a mean ± std over the profile's seeds; a gap is a win only when the two
intervals do not overlap (:mod:`timid.experiments.stats`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from timid import paths, tasksets
from timid.data import TASK_SEPARATOR
from timid.experiments.chapters import seeds, side_seeds
from timid.experiments.grid import Cell, grid
from timid.experiments.stats import mean_std, verdict, versus_chance
from timid.profiles import get_profile

SETTINGS = ("per task", "together", "unseen")
WEAK = ("timid", "full")
PSEUDO = "timid_pseudo"
OVERALL = "overall"
#: Prompt encoders of the comparison: MiniLM ships with the package, CLIP needs its weights.
ENCODERS = ("minilm", "clip")


def tasks_of(profile: str) -> tuple[str, ...]:
    return get_profile(profile).dataset.tasks


def together_key(profile: str) -> str:
    """The task key of one model for every task of ``profile``'s dataset (``all``)."""
    tasks = tasks_of(profile)
    return tasksets.select(",".join(tasks), available=tasks).key


def prompt_cells(profile: str) -> list[Cell]:
    """Per task, together and unseen: TIMID's cells whose numbers depend on the prompts."""
    tasks = tasks_of(profile)
    keys = [*tasks, together_key(profile),
            *(tasksets.select(",".join(tasks), held, tasks).key for held in tasks)]
    return grid([profile], [WEAK], keys, side_seeds(profile))


def normal_only(profile: str) -> list[tuple[str, str]]:
    """The normal-only (model, variant) pairs of ``profile``: the LSTM auto-encoder and
    TIMID from pseudo-mistakes with each synthesis of ``experiments.synthesis`` (None: all)."""
    from timid.models import get_spec

    chosen = get_profile(profile).experiments.synthesis
    variants = get_spec(PSEUDO).variants
    unknown = sorted(set(chosen or ()) - set(variants))
    if unknown:
        raise ValueError(f"profile {profile!r}: {PSEUDO} has no synthesis {unknown[0]!r} "
                         f"(choose from: {', '.join(variants)})")
    return [("lstm_ae", "default"), *((PSEUDO, v) for v in variants if chosen is None or v in chosen)]


def normal_only_cells(profile: str) -> list[Cell]:
    """The normal-only models and weakly supervised TIMID, per task."""
    return grid([profile], [WEAK, *normal_only(profile)], tasks_of(profile), seeds(profile))


def setting(key: str) -> str:
    """``per task``, ``together`` or ``unseen``: how a run of task key ``key`` learnt."""
    if tasksets.single_task(key) is not None:
        return "per task"
    return "unseen" if tasksets.held_out_task(key) else "together"


def by_task(table: pd.DataFrame) -> pd.DataFrame:
    """A grid's tidy table with the tested task in ``task`` and the run's key in ``trained``.

    A several-task run's ``<domain>/<task>`` rows become that domain and task; its other
    rows (the pooled domains, the training time) belong to the task ``overall``, or to
    the held-out task of a leave-one-task-out run; a one-task run's rows keep their task.
    The column ``setting`` says how the run learnt (:func:`setting`).
    """
    out = table.copy()
    out["trained"] = out["task"]
    split = out["domain"].str.partition(TASK_SEPARATOR)
    out["domain"] = split[0]
    whole = out["trained"].map(_whole_run_task)
    out["task"] = np.where(split[1] != "", split[2], whole)
    out["setting"] = out["trained"].map(setting)
    return out


def _whole_run_task(key: str) -> str:
    """The task a run's rows that name no task belong to."""
    return tasksets.single_task(key) or tasksets.held_out_task(key) or OVERALL


def prompt_comparison(summary: pd.DataFrame, metric: str = "F1", domain: str = "sim",
                      scale: float = 100.0) -> pd.DataFrame:
    """Per tested task: per-task, together and unseen ``metric`` and the verdicts between them.

    ``summary`` is :func:`timid.experiments.stats.aggregate` of :func:`by_task` with the
    keys ``setting, task, domain, metric``.
    """
    rows = summary[(summary["metric"] == metric) & (summary["domain"] == domain)]
    out = []
    for task, group in rows.groupby("task", sort=False):
        if task == OVERALL:
            continue
        found = {r["setting"]: r for _, r in group.iterrows()}
        line = {"task": task}
        for name in SETTINGS:
            r = found.get(name)
            line[name] = "-" if r is None else mean_std(r["mean"], r["std"], int(r["n"]), scale)
        for other in ("together", "unseen"):
            pair = found.get(other), found.get("per task")
            line[f"{other} vs per task"] = ("not measured" if any(r is None for r in pair)
                                            else verdict(*pair))
        out.append(line)
    return pd.DataFrame(out)


def unseen_against_chance(summary: pd.DataFrame, metric: str = "roc_auc", chance: float = 0.5,
                          domain: str = "sim", scale: float = 100.0) -> pd.DataFrame:
    """Each held-out task's ``metric`` (chance 0.5 for ROC-AUC) against chance and its per-task
    model, shown times ``scale`` (percent)."""
    rows = summary[(summary["metric"] == metric) & (summary["domain"] == domain)]
    out = []
    for task, group in rows.groupby("task", sort=False):
        found = {r["setting"]: r for _, r in group.iterrows()}
        if "unseen" not in found:
            continue
        unseen, own = found["unseen"], found.get("per task")
        out.append({"held-out task": task,
                    "unseen": mean_std(unseen["mean"], unseen["std"], int(unseen["n"]), scale),
                    "per-task model": "-" if own is None else
                    mean_std(own["mean"], own["std"], int(own["n"]), scale),
                    "vs chance": versus_chance(unseen, chance),
                    "vs per-task model": "not measured" if own is None else verdict(unseen, own)})
    return pd.DataFrame(out)


def encoder_unavailable(encoder: str, dataset: str, tasks: tuple[str, ...],
                        root: str | os.PathLike | None = None) -> str | None:
    """Why the prompt features of ``encoder`` cannot be had here, or ``None`` when they can
    (already extracted, or weights on disk to extract them from)."""
    from timid.errors import TimidError
    from timid.features.pretrained import resolve_pretrained
    from timid.features.prompts import PROMPT_ENCODERS

    if all(paths.prompt_feature_path(dataset, encoder, t, root).is_file() for t in tasks):
        return None
    default = getattr(PROMPT_ENCODERS[encoder], "default_weights", None)
    if default is None:
        return None  # shipped with a package: extracted on demand
    try:
        resolve_pretrained(default, download=False)
    except (TimidError, FileNotFoundError) as err:
        return f"the {encoder} weights are not on this machine: {err}"
    return None


KEYS = ("setting", "task", "domain", "metric")


def summarise(records: list[dict]) -> pd.DataFrame:
    """Mean, std and seeds per ``setting, task, domain, metric`` of a grid's records."""
    from timid.experiments.grid import records_table
    from timid.experiments.stats import aggregate

    return aggregate(by_task(records_table(records)), KEYS)


def encoder_summaries(profile: str, runs: str | os.PathLike, main: pd.DataFrame,
                      data_root: str | os.PathLike | None = None
                      ) -> tuple[dict[str, pd.DataFrame], dict[str, str]]:
    """The summary of the prompt cells with each prompt encoder of :data:`ENCODERS`, and why
    an encoder was not measured. ``main`` is the summary with the profile's own encoder; the
    others train into ``<runs>/prompts-<encoder>`` after their prompt features are extracted."""
    from timid.experiments.grid import run_records
    from timid.features.cache import extract_prompts

    own = get_profile(profile).features.prompt_encoder
    tasks = tasks_of(profile)
    summaries, reasons = {own: main}, {}
    for encoder in ENCODERS:
        if encoder == own:
            continue
        reason = encoder_unavailable(encoder, profile, tasks, data_root)
        if reason:
            reasons[encoder] = reason
            continue
        if not all(paths.prompt_feature_path(profile, encoder, t, data_root).is_file()
                   for t in tasks):
            extract_prompts(profile, encoder, tasks, root=data_root)
        records = run_records(prompt_cells(profile), os.path.join(runs, f"prompts-{encoder}"),
                              profile, data_root, {"prompt_encoder": encoder}, progress=False)
        summaries[encoder] = summarise(records)
    return summaries, reasons


def encoder_table(summary_by_encoder: dict[str, pd.DataFrame], reasons: dict[str, str],
                  metric: str = "roc_auc", domain: str = "sim") -> pd.DataFrame:
    """Per prompt encoder and held-out task: the unseen ``metric``, or why it was not measured."""
    out = []
    for encoder in ENCODERS:
        if encoder not in reasons and encoder not in summary_by_encoder:
            continue
        if encoder in reasons:
            out.append({"prompt encoder": encoder, "held-out task": "-", "unseen": "-",
                        "note": f"not measured here: {reasons[encoder]}"})
            continue
        table = unseen_against_chance(summary_by_encoder[encoder], metric, domain=domain)
        out += [{"prompt encoder": encoder, "held-out task": r["held-out task"],
                 "unseen": r["unseen"], "note": r["vs chance"]}
                for _, r in table.iterrows()]
    return pd.DataFrame(out)


def normal_only_comparison(summary: pd.DataFrame, metric: str = "F1", domain: str = "sim",
                           scale: float = 100.0) -> pd.DataFrame:
    """Per task, every normal-only model against weakly supervised TIMID (``metric``)."""
    rows = summary[(summary["metric"] == metric) & (summary["domain"] == domain)]
    out = []
    for task, group in rows.groupby("task", sort=False):
        index = {(r["model"], r["variant"]): r for _, r in group.iterrows()}
        weak = index.get(WEAK)
        for pair, r in index.items():
            if pair == WEAK:
                continue
            out.append({"task": task, "normal only": "/".join(pair),
                        "normal-only": mean_std(r["mean"], r["std"], int(r["n"]), scale),
                        "weak TIMID": "-" if weak is None else
                        mean_std(weak["mean"], weak["std"], int(weak["n"]), scale),
                        "verdict": "not measured" if weak is None else verdict(r, weak)})
    return pd.DataFrame(out)


# -- one video, two rules ------------------------------------------------------------------------
@dataclass
class TwoRules:
    """One test video scored by one model under each task's prompts, with each rule's labels."""

    key: str
    own_task: str  # the task whose dataset the video comes from
    fps: float
    satisfied: dict[str, bool]  # does the execution comply with each task
    labels: dict[str, np.ndarray]  # frame labels of each task's mistake, from the trace
    scores: dict[str, np.ndarray]  # frame probabilities under each task's prompts


def split_by_rules(dataset: str, tasks: tuple[str, ...], root: str | os.PathLike | None = None,
                   domain: str = "sim") -> list[tuple[Any, dict[str, bool], dict[str, np.ndarray]]]:
    """Test episodes whose execution satisfies one of ``tasks`` and breaks another, with
    whether it satisfies each (the LTLf evaluator on the episode's trace) and each task's
    frame labels."""
    from timid.io import read_json
    from timid.manifest import load_manifest
    from timid.specs import get_task

    found = []
    for episode in load_manifest(dataset, root).select(split="test", domain=domain):
        if episode.task not in tasks:
            continue
        trace = read_json(paths.trace_path(dataset, episode.id, root))["propositions"]
        satisfied = {t: get_task(t).satisfied(trace, episode.fps) for t in tasks}
        if len(set(satisfied.values())) > 1:
            labels = {t: get_task(t).frame_labels(trace, episode.fps) for t in tasks}
            found.append((episode, satisfied, labels))
    return found


def two_rules(module, dataset: str, tasks: tuple[str, ...],
              root: str | os.PathLike | None = None) -> TwoRules | None:
    """The test video that two rules judge apart with the most mistake frames of the rule it
    breaks (first view; ties to the first id), scored by ``module`` (a model of several
    tasks) under each task's prompts; ``None`` when no test execution is judged apart."""
    from timid.data import LoadedVideo
    from timid.features.cache import read_features
    from timid.metrics import segments_to_frames

    candidates = []
    for episode, satisfied, labels in split_by_rules(dataset, tasks, root):
        broken = sum(int(labels[t].sum()) for t in tasks if not satisfied[t])
        candidates.append((-broken, episode.id, episode, satisfied, labels))
    if not candidates:
        return None
    _, _, episode, satisfied, labels = min(candidates, key=lambda c: c[:2])
    view = episode.views[0]
    backbone = module.feature_meta["backbone"]
    features = read_features(paths.feature_path(dataset, backbone, episode.id, view, root))
    length = int(module.feature_meta.get("segment_length", 16))
    scores = {}
    for task in tasks:
        item = LoadedVideo(paths.video_key(episode.id, view), int(not satisfied[task]), features,
                           labels[task], None, episode.domain, length, task)
        scores[task] = segments_to_frames(module.score_video(item), episode.n_frames, length)
    return TwoRules(paths.video_key(episode.id, view), episode.task, float(episode.fps),
                    satisfied, labels, scores)
