"""The alarm statistics of the monitoring section on a planted test split, by hand."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from timid.data import LoadedVideo
from timid.experiments.alarms import alarm_summary, checkpoint_alarm, run_statistics

SEGMENTS = {  # key: (label, segment truth, causal probabilities)
    "m1": (1, [0, 0, 1, 1], [0.1, 0.2, 0.9, 0.9]),  # onset 2, alarm 2: on time
    "m2": (1, [0, 1, 1, 1], [0.1, 0.2, 0.3, 0.8]),  # onset 1, alarm 3: two segments late
    "n1": (0, [0, 0, 0, 0], [0.1, 0.7, 0.1, 0.1]),  # a false alarm at segment 1
    "n2": (0, [0, 0, 0, 0], [0.1, 0.1, 0.1, 0.1]),
}


class Planted:
    """A model whose causal scores are planted; offline it returns the truth itself."""

    alarm = {"threshold": 0.5, "hysteresis": 0.1, "rise": 1, "fall": 2}

    def score_causal(self, item):
        return np.array(SEGMENTS[item.key][2])

    def score_video(self, item):
        return np.array(SEGMENTS[item.key][1], dtype=float)


def items():
    return [LoadedVideo(key, label, None, np.repeat(np.array(truth, np.uint8), 16))
            for key, (label, truth, _) in SEGMENTS.items()]


def test_run_statistics_by_hand():
    stats, videos, _ = run_statistics(Planted(), items(), Planted.alarm, fps=8)
    assert stats["within_one"] == 0.5 and stats["missed"] == 0
    assert stats["median_delay_segments"] == 1.0  # median of delays 0 and 2
    assert stats["median_delay_seconds"] == 2.0  # 1 segment of 16 frames at 8 fps
    assert stats["false_alarm_rate"] == 0.5 and stats["threshold"] == 0.5
    # the paper's AP of the truth itself: at threshold 0 all 16 segments are positive (precision
    # 5/16), at the 10 others exactly the 5 mistake segments (precision 1)
    assert stats["offline_ap"] == pytest.approx((5 / 16 + 10) / 11)
    assert videos["onset"].tolist()[:2] == [2, 1] and videos["first_alarm"].tolist()[:3] == [2, 3, 1]
    assert videos["delay"].tolist()[:2] == [0, 2] and videos["delay"].isna().tolist()[2:] == [True, True]


def test_a_checkpoint_with_its_alarm_keeps_it():
    assert checkpoint_alarm(Planted(), "unused") == (Planted.alarm, "checkpoint")


def test_summary_is_mean_and_std_over_seeds():
    tidy = pd.DataFrame([{"task": "mutex", "domain": "sim", "seed": s, "metric": "within_one",
                          "value": v} for s, v in ((0, 0.5), (1, 1.0))])
    table = alarm_summary(tidy)
    # mean 0.75, std (ddof 1) of (0.5, 1.0) = 0.3536, shown in percent
    assert table.loc[("mutex", "sim"), "alarm within 1 segment of onset"] == "75.0 ± 35.4"
    assert table.loc[("mutex", "sim"), "seeds"] == 2


def test_the_delay_figure_counts_each_delay_and_the_missed_videos():
    import matplotlib

    matplotlib.use("Agg")
    from timid.viz.alarms import plot_alarm_delays

    videos = pd.DataFrame([
        {"task": "mutex", "label": 1, "onset": 2, "first_alarm": 2, "delay": 0},
        {"task": "mutex", "label": 1, "onset": 1, "first_alarm": 4, "delay": 3},
        {"task": "mutex", "label": 1, "onset": 1, "first_alarm": 1, "delay": 0},
        {"task": "mutex", "label": 1, "onset": 3, "first_alarm": None, "delay": None},
        {"task": "mutex", "label": 0, "onset": None, "first_alarm": 2, "delay": None},
        {"task": "mutex", "label": 0, "onset": None, "first_alarm": None, "delay": None},
    ])
    ax = plot_alarm_delays(videos).axes[0]
    heights = [patch.get_height() for patch in ax.patches if patch.get_width() < 1.5]
    assert heights == [0, 2, 0, 0, 1, 1]  # delays -1..3, then one never alarmed
    assert "false alarms on 50% of normal videos" in ax.get_title()
