"""The signal ladder: where the mistake's signal is lost between the pixels and the models.

Rungs, per task, on the same simulated test split:

* **perception**: a linear probe per proposition the task is about (``lion``, ``ball`` and
  both at once), a logistic regression on standardised segment features trained on the
  train split with the trace's truth (a segment holds a proposition when it holds in at least
  half its frames, the rule of :func:`timid.features.segments.segment_labels`); both at once
  is also read as its atoms' conjunction, the product of their probes' probabilities
  (:data:`CONJOINED`: a quadrant that one linear boundary cuts badly, two cut well);
* **strong supervision**: the same probe trained on the segment labels of the mistake (its
  frame labels): an upper bound the weakly supervised models never get; read per video too
  (its highest segment score against the video's label: ``video_roc_auc``), the most that a
  model's video-level detection could get from these features with a linear read-out;
* **perfect perception**: the models trained and tested on the ``trace`` backbone
  (:mod:`timid.features.trace`), through the normal engine;
* **real features**: the same models on the profile's backbone.

Probes score segment average precision (:func:`sklearn.metrics.average_precision_score`)
and ROC-AUC; a probe's segments are those of every view of every execution of the split.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
import pandas as pd
from sklearn.linear_model import LogisticRegression
from sklearn.metrics import average_precision_score, roc_auc_score
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from timid import paths
from timid.checks import load_labels
from timid.errors import TimidError
from timid.features.cache import read_features
from timid.features.segments import SEGMENT_LENGTH, segment_labels
from timid.features.trace import PROPOSITIONS, conjoined, proposition_shares
from timid.io import read_json
from timid.manifest import load_manifest

MISTAKE = "mistake"  # the probe target of the strong-supervision rung
RUNGS = ("perception", "strong supervision", "perfect perception", "real features")
PROBE_C = 1.0  # the logistic regression's inverse L2 strength on standardised features
#: The suffix of a conjunction's target read as the product of its atoms' probes.
CONJOINED = " (product)"


def probed_propositions(task: str) -> tuple[str, ...]:
    """What the perception rung probes for ``task``: its atomic propositions that the trace
    backbone knows, and their conjunction when there are two (``lion&ball``)."""
    from timid.specs import get_task

    atoms = tuple(p for p in PROPOSITIONS if "&" not in p and p in get_task(task).propositions)
    return atoms + (("&".join(atoms),) if len(atoms) == 2 else ())


@dataclass
class Segments:
    """Every segment of one split of one task: its features and the truth of each target."""

    features: np.ndarray  # (N, D), the crops' mean
    truth: dict[str, np.ndarray]  # target -> (N,) 0/1
    videos: np.ndarray | None = None  # (N,) the index of each segment's video, when known
    video_labels: np.ndarray | None = None  # (V,) each video's label (the execution's)


def split_videos(dataset: str, task: str, split: str, root: str | os.PathLike | None = None,
                 domain: str = "sim"):
    """``(episode, view, truth)`` of every video of ``split``; ``truth`` maps each of
    :data:`~timid.features.trace.PROPOSITIONS` (held in at least half a segment's frames)
    and the mistake (its segment labels) to ``(T,)`` 0/1."""
    episodes = load_manifest(dataset, root).select(task=task, split=split, domain=domain)
    if not episodes:
        raise TimidError(f"dataset {dataset!r}: no {domain} {split} execution of task {task!r}")
    for episode in episodes:
        propositions = read_json(paths.trace_path(dataset, episode.id, root))["propositions"]
        held = proposition_shares(propositions, SEGMENT_LENGTH) >= 0.5
        truth = {name: held[:, i].astype(np.uint8) for i, name in enumerate(PROPOSITIONS)}
        truth[MISTAKE] = segment_labels(load_labels(paths.labels_path(dataset, episode.id, root)))
        for view in episode.views:
            yield episode, view, truth


def stack_truth(truths: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """The videos' truths of :func:`split_videos`, target by target, end to end."""
    return {name: np.concatenate([t[name] for t in truths]) for name in truths[0]}


def split_segments(dataset: str, task: str, split: str, backbone: str,
                   root: str | os.PathLike | None = None, domain: str = "sim") -> Segments:
    """The segments of ``split`` (every view, features of ``backbone``) with their truth."""
    features, truths, labels = [], [], []
    for episode, view, truth in split_videos(dataset, task, split, root, domain):
        path = paths.feature_path(dataset, backbone, episode.id, view, root)
        array = read_features(path, backbone)
        if len(array[0]) != len(truth[MISTAKE]):
            raise TimidError(f"{path}: {len(array[0])} segments, its trace has "
                             f"{len(truth[MISTAKE])}")
        features.append(array.mean(axis=0))
        truths.append(truth)
        labels.append(episode.label)
    videos = np.concatenate([np.full(len(t[MISTAKE]), k) for k, t in enumerate(truths)])
    return Segments(np.concatenate(features).astype(np.float64), stack_truth(truths), videos,
                    np.asarray(labels))


def probe_scores(train: Segments, test: Segments, target: str) -> np.ndarray | None:
    """The test probabilities of a linear probe of ``target`` fitted on ``train``; ``None``
    when either split holds one class only."""
    y_train, y_test = train.truth[target], test.truth[target]
    if len(set(y_train)) < 2 or len(set(y_test)) < 2:
        return None
    model = make_pipeline(StandardScaler(), LogisticRegression(C=PROBE_C, max_iter=2000))
    model.fit(train.features, y_train)
    return model.predict_proba(test.features)[:, 1]


def score_probe(test: Segments, target: str, scores: np.ndarray | None) -> dict[str, float]:
    """Segment AP, ROC-AUC and the share of positive test segments (AP's chance level) of
    ``scores`` against ``target``; for the mistake, when ``test`` knows its videos, the video
    ROC-AUC of each video's highest segment score (``nan`` otherwise and without scores)."""
    y_test = test.truth[target]
    positives = float(y_test.mean())
    if scores is None:
        return {"ap": np.nan, "roc_auc": np.nan, "video_roc_auc": np.nan, "positives": positives}
    return {"ap": float(average_precision_score(y_test, scores)),
            "roc_auc": float(roc_auc_score(y_test, scores)),
            "video_roc_auc": video_read_out(test, scores) if target == MISTAKE else np.nan,
            "positives": positives}


def probe(train: Segments, test: Segments, target: str) -> dict[str, float]:
    """Fit a linear probe of ``target`` on ``train`` and score it on ``test``
    (:func:`score_probe`)."""
    return score_probe(test, target, probe_scores(train, test, target))


def probe_targets(train: Segments, test: Segments, targets) -> dict[str, dict[str, float]]:
    """:func:`probe` of each of ``targets``, and each conjunction of them (``lion&ball``) whose
    atoms are among them also read as the product of its atoms' probes (its target name and
    :data:`CONJOINED`; ``nan`` when an atom's probe is)."""
    scores = {target: probe_scores(train, test, target) for target in targets}
    found = {target: score_probe(test, target, scores[target]) for target in targets}
    for target, atoms in conjoined(targets).items():
        parts = [scores[atom] for atom in atoms]
        product = None if any(part is None for part in parts) else np.prod(parts, axis=0)
        found[target + CONJOINED] = score_probe(test, target, product)
    return found


def video_read_out(segments: Segments, scores: np.ndarray) -> float:
    """The video ROC-AUC of each video's highest segment score; ``nan`` without the videos
    or with one class of video."""
    if segments.videos is None or len(set(segments.video_labels)) < 2:
        return np.nan
    highest = np.full(len(segments.video_labels), -np.inf)
    np.maximum.at(highest, segments.videos, scores)
    return float(roc_auc_score(segments.video_labels, highest))


def probe_rungs(dataset: str, tasks, backbone: str, root: str | os.PathLike | None = None,
                fit: str = "train", score: str = "test") -> pd.DataFrame:
    """The perception and strong-supervision rungs of every task: one row per probe
    (task, rung, target, backbone, ap, roc_auc, positives), fitted on split ``fit`` and
    scored on split ``score`` (``val`` to choose the features, ``test`` to report)."""
    rows = []
    for task in tasks:
        train = split_segments(dataset, task, fit, backbone, root)
        test = split_segments(dataset, task, score, backbone, root)
        probed = probe_targets(train, test, probed_propositions(task))
        probed[MISTAKE] = probe(train, test, MISTAKE)
        for target, scored in probed.items():
            rung = "strong supervision" if target == MISTAKE else "perception"
            rows.append({"task": task, "rung": rung, "target": target, "backbone": backbone}
                        | scored)
    return pd.DataFrame(rows)


def model_rungs(summary: pd.DataFrame, rung: str, metric: str = "F1",
                domain: str = "sim") -> pd.DataFrame:
    """A model rung from a grid's aggregated table (:func:`timid.experiments.stats.aggregate`):
    one row per (task, model, variant) with the metric's mean, std and seed count."""
    rows = summary[(summary["metric"] == metric) & (summary["domain"] == domain)]
    rows = rows.assign(rung=rung, target=rows["model"] + "/" + rows["variant"])
    return rows[["task", "rung", "target", "mean", "std", "n"]].reset_index(drop=True)


def better_read_outs(rows: pd.DataFrame, score: str, keys=()) -> pd.Series:
    """Each proposition's best ``score`` over its read-outs (a conjunction by its own probe and
    as the product of its atoms', :func:`probe_targets`), per ``keys`` and proposition."""
    return rows.groupby([*keys, rows["target"].str.removesuffix(CONJOINED)])[score].max()


def losses(ladder: pd.DataFrame, task: str) -> dict[str, float]:
    """Where ``task`` loses its signal, in points of percent (:func:`ladder_table`'s rows):
    ``perception`` 100 minus the weakest proposition's AP (a conjunction's by the better of
    its two read-outs, :func:`probe_targets`, when the rows name their targets), ``supervision`` 100
    minus the best model's F1 on perfect perception (what video labels and the models miss
    with perfect input), ``features`` that F1 minus the best model's F1 on real features."""
    rows = ladder[ladder["task"] == task]

    def best(rung):
        scores = rows.loc[rows["rung"] == rung, "score"].dropna()
        return max(scores) if len(scores) else np.nan

    perception = rows[rows["rung"] == "perception"]
    # each proposition by its better read-out; rows without targets each their own
    weakest = (better_read_outs(perception, "score") if "target" in perception
               else perception["score"]).min()
    perfect, real = best("perfect perception"), best("real features")
    return {"perception": 100 - weakest, "supervision": 100 - perfect,
            "features": perfect - real}


LOSS_WORDS = {"perception": "in perception (the weakest proposition's probe)",
              "supervision": "in weak supervision and the models (the best F1 on perfect "
                             "perception)",
              "features": "between perfect perception and the real features (the best F1 of "
                          "each)"}


def largest_loss(ladder: pd.DataFrame, task: str) -> str:
    """One sentence: where ``task`` loses the most signal (:func:`losses`)."""
    found = {name: value for name, value in losses(ladder, task).items() if not np.isnan(value)}
    if not found:
        return f"On {task}, no rung was measured."
    name = max(found, key=found.get)
    others = ", ".join(f"{other} {value:.0f}" for other, value in found.items() if other != name)
    return (f"On {task}, the most is lost {LOSS_WORDS[name]}, {found[name]:.0f} points"
            + (f" (against {others})." if others else "."))


def ladder_table(probes: pd.DataFrame, *models: pd.DataFrame) -> pd.DataFrame:
    """Probes and model rungs (:func:`model_rungs`) in one table: ``score`` in percent (probe
    AP or model F1) and its spread over seeds (``std``, NaN for probes)."""
    columns = ["task", "rung", "target", "metric", "score", "std", "n"]
    parts = [probes.assign(score=100 * probes["ap"], std=np.nan, n=1, metric="segment AP")]
    parts += [rung.assign(score=100 * rung["mean"], std=100 * rung["std"], metric="F1")
              for rung in models]
    return pd.concat([part[columns] for part in parts], ignore_index=True)
