"""Metric bars: one bar per (group, hue), its height the mean and its error bar the std."""

import numpy as np
import pandas as pd

from timid.viz.experiments import plot_metric_bars, seeds_note


def test_bars_show_means_and_spreads_in_percent():
    summary = pd.DataFrame({
        "task": ["mutex", "mutex", "ordering", "ordering"],
        "variant": ["full", "semantic_only", "full", "semantic_only"],
        "metric": ["F1"] * 4, "mean": [0.5, 0.4, 0.6, 0.3], "std": [0.1, np.nan, 0.05, 0.0],
        "n": [3, 1, 3, 3]})
    fig = plot_metric_bars(summary, "F1", "task", "variant")
    bars = fig.axes[0].patches
    assert sorted(round(b.get_height(), 6) for b in bars) == [30, 40, 50, 60]
    segments = [c for c in fig.axes[0].containers if hasattr(c, "lines") and c.lines[2]]
    heights = sorted(round(float(np.ptp(seg[:, 1])), 6) for c in segments
                     for seg in c.lines[2][0].get_segments())
    assert heights == [0, 0, 10, 20]  # 2 std: 0.05 and 0.1 in percent, NaN drawn as 0
    assert [t.get_text() for t in fig.axes[0].get_xticklabels()] == ["mutex", "ordering"]
    assert fig.axes[0].get_title() == "1-3 seeds" and not fig.axes[0].texts  # nothing in the bars
    legend = fig.axes[0].get_legend().get_window_extent()
    assert legend.x0 >= fig.axes[0].get_window_extent().x1  # beside the axes, not over a bar


def test_configuration_labels_break_at_the_slash_and_seed_counts_read_as_words():
    summary = pd.DataFrame({"configuration": ["timid/full", "lstm_ae/default"], "domain": "sim",
                            "metric": "F1", "mean": [0.5, 0.4], "std": [0.0, 0.0], "n": [1, 1]})
    fig = plot_metric_bars(summary, "F1", "configuration", "domain", title="mutex")
    labels = [t.get_text() for t in fig.axes[0].get_xticklabels()]
    assert labels == ["timid/\nfull", "lstm_ae/\ndefault"] and fig.axes[0].get_title() == "mutex (one seed)"
    assert seeds_note([3, 3]) == "3 seeds" and seeds_note([]) == "no runs"
