"""The signal ladder's figure: one task's rungs as bars, probes by AP, models by F1."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from timid.experiments.signal import RUNGS


def plot_ladder(ladder: pd.DataFrame, task: str, ax=None):
    """Bars of one task's ladder (:func:`timid.experiments.signal.ladder_table`), grouped and
    coloured by rung in ladder order, error bars the spread over seeds; a dashed line per
    probe at its chance level when the table has one (``positives``)."""
    rows = ladder[ladder["task"] == task].copy()
    rows["order"] = rows["rung"].map({rung: i for i, rung in enumerate(RUNGS)})
    rows = rows.sort_values("order", kind="stable").reset_index(drop=True)
    if ax is None:
        _, ax = plt.subplots(figsize=(max(6.0, 0.55 * len(rows) + 2), 3.8))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    x = np.arange(len(rows))
    for i, rung in enumerate(RUNGS):
        mine = rows["rung"] == rung
        if mine.any():
            ax.bar(x[mine], rows.loc[mine, "score"], 0.8, yerr=rows.loc[mine, "std"].fillna(0),
                   capsize=3, color=colours[i % len(colours)], label=f"{rung} ({rows.loc[mine, 'metric'].iloc[0]})")
    ax.set_xticks(x, rows["target"], rotation=35, ha="right", fontsize=8)
    ax.set(ylabel="score (%)", ylim=(0, 100), title=f"{task}: the signal ladder")
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.figure.tight_layout()
    return ax.figure
