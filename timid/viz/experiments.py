"""Figures of the experiment chapters: metric bars with their spread over seeds."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd


def seeds_note(counts) -> str:
    """How many seeds the bars average, in words, for a title: "one seed", "3 seeds", "1-3 seeds"."""
    counts = sorted({int(n) for n in counts if not np.isnan(n)})
    if not counts:
        return "no runs"
    if counts == [1]:
        return "one seed"
    low, high = counts[0], counts[-1]
    return f"{high} seeds" if low == high else f"{low}-{high} seeds"


def plot_metric_bars(summary: pd.DataFrame, metric: str, group: str, hue: str,
                     title: str = "", scale: float = 100.0, ylabel: str | None = None, ax=None):
    """Bars of ``metric`` (mean, error bar = std over seeds) per ``group`` and ``hue``.

    ``summary`` is :func:`timid.experiments.stats.aggregate` output; ``group`` and
    ``hue`` are two of its columns (e.g. ``task`` and ``label``). The title says over how many
    seeds (:func:`seeds_note`); a ``model/variant`` tick label breaks at its slash, and the
    legend stands beside the axes, never over a bar.
    """
    picked = summary[summary["metric"] == metric]
    groups = list(dict.fromkeys(picked[group]))
    hues = list(dict.fromkeys(picked[hue]))
    if ax is None:
        _, ax = plt.subplots(figsize=(max(5.0, 1.1 * len(groups) * len(hues) ** 0.5 + 3), 3.4))
    width = 0.8 / max(1, len(hues))
    for j, name in enumerate(hues):
        rows = picked[picked[hue] == name].set_index(group).reindex(groups)
        x = np.arange(len(groups)) + (j - (len(hues) - 1) / 2) * width
        means, stds = rows["mean"].to_numpy() * scale, rows["std"].fillna(0).to_numpy() * scale
        ax.bar(x, means, width, yerr=stds, capsize=3, label=str(name))
    ax.set_xticks(np.arange(len(groups)), [str(g).replace("/", "/\n") for g in groups],
                  fontsize=8)
    if len(groups) > 4:
        ax.tick_params(axis="x", labelrotation=35)
        for label in ax.get_xticklabels():
            label.set_horizontalalignment("right")
    note = seeds_note(picked["n"])
    ax.set(ylabel=ylabel or metric, title=f"{title} ({note})" if title else note)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    ax.figure.tight_layout()
    return ax.figure
