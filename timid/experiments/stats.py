"""Seeds aggregated into mean ± standard deviation, and the rule that calls a win.

A difference between two configurations is a *win* only when the two
``mean ± std`` intervals do not overlap, i.e. ``|mean_a - mean_b| > std_a + std_b``
(standard deviations over seeds, ``ddof=1``); otherwise it is *within noise*.
With fewer than two seeds on either side there is no spread to judge by and the
verdict is *one seed*.
"""

from __future__ import annotations

import math

import pandas as pd

KEYS = ("dataset", "model", "variant", "task", "domain", "metric")
WIN, LOSS, NOISE, ONE_SEED = "win", "loss", "within noise", "one seed"


def aggregate(table: pd.DataFrame, keys: tuple[str, ...] = KEYS) -> pd.DataFrame:
    """Mean, standard deviation (NaN for one seed) and seed count per group of ``keys``."""
    grouped = table.groupby(list(keys), sort=False)["value"]
    summary = grouped.agg(mean="mean", std=lambda v: v.std(ddof=1) if len(v) > 1 else math.nan,
                          n="count")
    return summary.reset_index()


def verdict(a: pd.Series | dict, b: pd.Series | dict, higher_is_better: bool = True) -> str:
    """``win``/``loss`` of ``a`` against ``b`` when their mean ± std intervals are apart."""
    if min(a["n"], b["n"]) < 2:
        return ONE_SEED
    difference = a["mean"] - b["mean"]
    if abs(difference) <= a["std"] + b["std"]:
        return NOISE
    return WIN if (difference > 0) == higher_is_better else LOSS


def versus_chance(a: pd.Series | dict, chance: float) -> str:
    """``above chance``/``below chance`` when ``a``'s mean is farther from ``chance`` than its
    std, ``at chance`` otherwise, ``one seed`` when there is no spread."""
    if a["n"] < 2:
        return ONE_SEED
    if abs(a["mean"] - chance) <= a["std"]:
        return "at chance"
    return "above chance" if a["mean"] > chance else "below chance"


def mean_std(mean: float, std: float, n: int, scale: float = 1.0, digits: int = 1) -> str:
    """``"71.2 ± 2.8"`` (or just the mean for one seed, ``"n/a"`` when missing)."""
    if mean is None or (isinstance(mean, float) and math.isnan(mean)):
        return "n/a"
    if n < 2 or std is None or math.isnan(std):
        return f"{mean * scale:.{digits}f}"
    return f"{mean * scale:.{digits}f} ± {std * scale:.{digits}f}"


def pivot(summary: pd.DataFrame, rows: list[str], metrics: dict[str, str],
          percent: tuple[str, ...] = ("AP", "AR", "F1", "pr_auc", "roc_auc", "video_roc_auc"),
          digits: int = 1) -> pd.DataFrame:
    """A display table: ``rows`` as index, one ``mean ± std`` column per metric, and ``seeds``.

    ``metrics`` maps metric names to column titles; metrics in ``percent`` are shown x100.
    """
    picked = summary[summary["metric"].isin(metrics)].copy()
    picked["text"] = [mean_std(r.mean, r.std, r.n, 100.0 if r.metric in percent else 1.0,
                               digits if r.metric in percent else 3)
                      for r in picked.itertuples()]
    table = picked.pivot_table(index=rows, columns="metric", values="text", aggfunc="first",
                               sort=False)
    table = table[[m for m in metrics if m in table.columns]].rename(columns=metrics)
    seeds = picked.groupby(rows, sort=False)["n"].min()
    table["seeds"] = seeds.reindex(table.index).astype(int)
    table.columns.name = None
    return table.fillna("")
