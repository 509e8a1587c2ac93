"""The performance page's figure: inference time against video length, each mode with its fit."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

MODE_LABELS = {"full": "full model, one pass", "causal": "causal mode, one pass",
               "stream": "causal stream, segment by segment", "prefix": "full model on every prefix"}


def plot_inference_scaling(scaling: dict, ax=None):
    """Measured seconds against segments (log-log) per mode of ``scaling["modes"]``, the fitted
    ``a T + b T^2`` as a line, and a dotted vertical line where a mode's quadratic term
    overtakes its linear one (its ``crossover``, when within the lengths measured)."""
    if ax is None:
        _, ax = plt.subplots(figsize=(6.5, 4.2))
    for mode, result in scaling["modes"].items():
        lengths, seconds = np.asarray(result["lengths"], float), np.asarray(result["seconds"], float)
        fit = result["fit"]
        points = ax.loglog(lengths, seconds, "o", label=f"{MODE_LABELS.get(mode, mode)} "
                           f"(T^{fit['exponent']:.2f})")[0]
        grid = np.geomspace(lengths.min(), lengths.max(), 100)
        ax.loglog(grid, fit["linear_s"] * grid + fit["quadratic_s"] * grid ** 2, "-",
                  color=points.get_color(), linewidth=1)
        crossover = fit.get("crossover")
        if crossover is not None and lengths.min() <= crossover <= lengths.max():
            ax.axvline(crossover, linestyle=":", color=points.get_color(), linewidth=1)
    ax.set(xlabel="video length (segments of 16 frames)", ylabel="inference time (s)",
           title="TIMID inference time against video length")
    ax.legend(fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    ax.figure.tight_layout()
    return ax.figure
