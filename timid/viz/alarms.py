"""The monitoring section's figure: when the alarm fires against the ground-truth onset."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd


def plot_alarm_delays(videos: pd.DataFrame, title: str = ""):
    """Per task, mistake videos counted by alarm delay in segments (first alarm - onset, all
    seeds), the never-alarmed ones as a last bar, the window of one segment shaded; the share
    of normal videos with a false alarm in each panel's title.

    ``videos``: :func:`timid.experiments.alarms.alarm_table`'s per-video rows.
    """
    tasks = sorted(videos["task"].unique())
    fig, axes = plt.subplots(1, len(tasks), figsize=(4.6 * len(tasks), 3.2), squeeze=False)
    for ax, task in zip(axes[0], tasks):
        rows = videos[videos["task"] == task]
        mistakes = rows[(rows["label"] == 1) & rows["onset"].notna()]
        delays = mistakes["delay"].dropna().astype(int)
        missed = int(mistakes["delay"].isna().sum())
        low, high = (int(delays.min()), int(delays.max())) if len(delays) else (-1, 1)
        values = np.arange(min(low, -1), max(high, 1) + 1)
        ax.axvspan(-1.5, 1.5, color="tab:green", alpha=0.15, label="within 1 segment")
        ax.bar(values, [int((delays == v).sum()) for v in values], color="tab:blue",
               label="alarmed")
        ax.bar([values[-1] + 2], [missed], color="tab:red", label="never alarmed")
        ax.set_xticks(list(values) + [values[-1] + 2],
                      [str(v) for v in values] + ["none"], fontsize=7)
        normals = rows[rows["label"] == 0]
        false = normals["first_alarm"].notna().mean() if len(normals) else float("nan")
        ax.set(title=f"{task}: false alarms on {100 * false:.0f}% of normal videos",
               xlabel="alarm delay (segments after the onset)", ylabel="mistake videos")
        ax.legend(fontsize=7)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig
