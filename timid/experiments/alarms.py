"""The monitor's alarm on a test split: does it fire when the mistake starts, and on normal videos?

For each finished run (a cell record: checkpoint, task, seed), the test videos of one domain
are scored as ``timid monitor`` scores them live: every segment from its past and present
alone (:meth:`~timid.models.base.MistakeModel.score_causal` on the cached features, equal to
the online stream, tested). The alarm is the checkpoint's, chosen on validation after
training; a checkpoint written before alarms were stored gets one chosen here on its
validation split by the same rule (:func:`timid.monitor.validation.choose_alarm`), and the
monitor's default when that split lacks normal or mistake videos (each run's rows say which
in ``alarm_from``). Per run:
the share of mistake videos whose first alarm is within one segment of the ground-truth
onset, the median delay in segments and seconds, and the false-alarm rate on normal videos
(:func:`timid.monitor.alarm.onset_statistics`); over seeds, mean ± std per task. Beside it,
how the causal scores compare with the offline ones (the model seeing the whole video) and
with the full model re-run on every prefix, the monitor's other mode.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np
import pandas as pd

from timid.monitor.alarm import DEFAULT_SETTINGS, Alarm, onset, onset_statistics

#: The figures of :func:`run_statistics`, with the titles of the chapter's table.
STATISTICS = {"within_one": "alarm within 1 segment of onset", "median_delay_segments":
              "median delay (segments)", "median_delay_seconds": "median delay (s)",
              "false_alarm_rate": "false alarms (normal videos)", "threshold": "threshold",
              "causal_ap": "AP causal", "offline_ap": "AP offline"}


def checkpoint_alarm(module, dataset: str, data_root: str | os.PathLike | None = None
                     ) -> tuple[dict[str, Any], str]:
    """The alarm settings of ``module`` and where they come from: ``checkpoint``,
    ``validation`` (chosen now on the dataset's validation split for the module's task) or
    ``default`` (that split lacks a class: :data:`~timid.monitor.alarm.DEFAULT_SETTINGS`)."""
    from timid.data import LoadedVideo, manifest_videos
    from timid.monitor.validation import choose_alarm

    if module.alarm:
        return module.alarm, "checkpoint"
    items = manifest_videos(dataset, module.task, "val", module.feature_meta["backbone"], data_root)
    settings = choose_alarm(module, [LoadedVideo.of(item) for item in items])
    return (settings, "validation") if settings else (dict(DEFAULT_SETTINGS), "default")


def video_alarms(items: list, causal: list[np.ndarray], alarm: Alarm) -> pd.DataFrame:
    """One row per video: key, label, onset segment, first alarm segment, delay (None where
    there is no onset or no alarm)."""
    rows = []
    for item, probabilities in zip(items, causal):
        first = alarm.first_alarm(probabilities)
        start = onset(item.load_frame_labels(), item.segment_length) if item.label else None
        rows.append({"key": item.key, "label": int(item.label), "onset": start,
                     "first_alarm": first,
                     "delay": None if start is None or first is None else first - start})
    return pd.DataFrame(rows, columns=["key", "label", "onset", "first_alarm", "delay"])


def run_statistics(module, items: list, settings: dict[str, Any], fps: float
                   ) -> tuple[dict[str, Any], pd.DataFrame, list[np.ndarray]]:
    """Alarm statistics of one run on ``items`` (loaded test videos), its per-video rows and
    the causal scores."""
    from timid.metrics import VideoScores, evaluate_scores

    alarm = Alarm(**{key: settings[key] for key in DEFAULT_SETTINGS})
    causal = [module.score_causal(item) for item in items]
    length = items[0].segment_length
    stats = onset_statistics([(int(i.label), p, i.load_frame_labels()) for i, p in zip(items, causal)],
                             alarm, fps, length)

    def ap(scores):
        return evaluate_scores([VideoScores(i.key, i.label, p, i.load_frame_labels(),
                                            i.segment_length) for i, p in zip(items, scores)])["AP"]

    stats |= {"threshold": settings["threshold"], "causal_ap": ap(causal),
              "offline_ap": ap([module.score_video(item) for item in items])}
    return stats, video_alarms(items, causal, alarm), causal


def prefix_agreement(module, items: list, causal: list[np.ndarray]) -> float:
    """The largest difference between the causal scores and the full model re-run on every
    prefix (the monitor's ``prefix`` mode) over ``items``."""
    from timid.models.base import MistakeModel

    return max(float(np.abs(MistakeModel.score_causal(module, item) - scores).max())
               for item, scores in zip(items, causal))


def alarm_table(records: list[dict], fps: float, domain: str = "sim",
                data_root: str | os.PathLike | None = None, compare_prefix: bool = False
                ) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Over finished cell records: the tidy table (``task, seed, domain, metric, value``, the
    metrics of :data:`STATISTICS` and the counts) and the per-video rows with their task, seed
    and ``alarm_from`` (:func:`checkpoint_alarm`)."""
    from timid.data import LoadedVideo
    from timid.engine import domain_test_sets, load

    tidy, videos = [], []
    for record in records:
        cell = record["cell"]
        module = load(record["checkpoint"])
        settings, source = checkpoint_alarm(module, cell["dataset"], data_root)
        items = [LoadedVideo.of(item) for item in
                 domain_test_sets(module, cell["dataset"], domain, data_root)[domain]]
        stats, rows, causal = run_statistics(module, items, settings, fps)
        if compare_prefix:
            stats["max_abs_causal_minus_prefix"] = prefix_agreement(module, items, causal)
        base = {"task": cell["task"], "seed": cell["seed"], "domain": domain}
        tidy += [base | {"metric": name, "value": np.nan if value is None else float(value)}
                 for name, value in stats.items()]
        videos.append(rows.assign(task=cell["task"], seed=cell["seed"], alarm_from=source))
    return pd.DataFrame(tidy), pd.concat(videos, ignore_index=True)


def alarm_summary(tidy: pd.DataFrame) -> pd.DataFrame:
    """Mean ± std over seeds per task and domain, one column per statistic."""
    from timid.experiments.stats import aggregate, pivot

    summary = aggregate(tidy, keys=("task", "domain", "metric"))
    return pivot(summary, ["task", "domain"], STATISTICS,
                 percent=("within_one", "false_alarm_rate", "causal_ap", "offline_ap"))
