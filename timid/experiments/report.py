"""Tables the chapters show: one reference against the others, with the verdict of each gap."""

from __future__ import annotations

import pandas as pd

from timid.experiments.stats import LOSS, NOISE, ONE_SEED, WIN, mean_std, pivot, verdict, versus_chance

#: The columns of :func:`release_table`.
RELEASE_COLUMNS = {"AP": "AP (%)", "AR": "AR (%)", "F1": "F1 (%)", "pr_auc": "PR-AUC (%)",
                   "roc_auc": "ROC-AUC (%)"}


def versus(summary: pd.DataFrame, reference: tuple[str, str], metric: str = "F1",
           domain: str = "sim", higher_is_better: bool = True, dataset: str | None = None,
           scale: float = 100.0) -> pd.DataFrame:
    """Per task, ``reference`` ``(model, variant)`` against every other configuration.

    Columns: task, configuration, reference and other ``mean ± std``, the difference
    of means and the verdict of :func:`timid.experiments.stats.verdict`.
    """
    rows = summary[(summary["metric"] == metric) & (summary["domain"] == domain)]
    if dataset is not None:
        rows = rows[rows["dataset"] == dataset]
    out = []
    for task, group in rows.groupby("task", sort=False):
        ref = group[(group["model"] == reference[0]) & (group["variant"] == reference[1])]
        if ref.empty:
            continue
        ref = ref.iloc[0]
        for other in group.itertuples():
            if (other.model, other.variant) == reference:
                continue
            other = group.loc[other.Index]
            out.append({
                "task": task, "against": f"{other['model']}/{other['variant']}",
                "/".join(reference): mean_std(ref["mean"], ref["std"], int(ref["n"]), scale),
                "other": mean_std(other["mean"], other["std"], int(other["n"]), scale),
                "difference": round((ref["mean"] - other["mean"]) * scale, 1),
                "verdict": verdict(ref, other, higher_is_better),
            })
    return pd.DataFrame(out)


def release_table(summary: pd.DataFrame, releases, dataset: str,
                  domain: str = "sim") -> pd.DataFrame:
    """Each ``(model, default, variant)`` of ``releases``: both rows of every task of ``dataset``
    that has the variant's (:data:`RELEASE_COLUMNS`, mean ± std, and the seeds)."""
    pairs = [(model, v) for model, default, variant in releases for v in (default, variant)]
    picked = pd.MultiIndex.from_frame(summary[["model", "variant"]]).isin(pairs)
    rows = summary[(summary["dataset"] == dataset) & (summary["domain"] == domain) & picked]
    table = pivot(rows, ["task", "model", "variant"], RELEASE_COLUMNS)
    order = [(task, model, v) for task in dict.fromkeys(rows["task"])
             for model, default, variant in releases if (task, model, variant) in table.index
             for v in (default, variant)]
    return table.reindex([key for key in order if key in table.index])


def releases_against_defaults(summary: pd.DataFrame, releases, metric: str = "F1",
                              domain: str = "sim", dataset: str | None = None) -> pd.DataFrame:
    """Per task, each ``(model, default, variant)`` of ``releases``: the variant against the
    default (the columns of :func:`versus`, the variant's ``mean ± std`` as ``release``)."""
    parts = [versus(summary[(summary["model"] == model)
                            & summary["variant"].isin([default, variant])],
                    (model, variant), metric, domain, dataset=dataset)
             .rename(columns={f"{model}/{variant}": "release"})
             for model, default, variant in releases]
    return pd.concat(parts, ignore_index=True)


#: How a sentence of :func:`findings` reads each verdict of :func:`versus`.
VERDICT_WORDS = {WIN: "better than", LOSS: "worse than",
                 NOISE: "not told apart over the seeds from", ONE_SEED: "on one seed beside"}


def findings(verdicts: pd.DataFrame, what: str) -> str:
    """The rows of :func:`versus` as sentences, one a task: the reference's ``what``, the
    configurations it is better or worse than or cannot be told from, then the count of
    verdicts over all tasks."""
    if verdicts.empty:
        return f"Nothing to compare on {what}: a configuration was not measured at this profile."
    reference = verdicts.columns[2]
    sentences = []
    for task, rows in verdicts.groupby("task", sort=False):
        parts = []
        for word, phrase in VERDICT_WORDS.items():
            picked = rows[rows["verdict"] == word]
            if len(picked):
                others = ", ".join(f"{r['against']} ({r['other']})" for _, r in picked.iterrows())
                parts.append(f"{phrase} {others}")
        sentences.append(f"On {task}, {reference}'s {what} is {rows[reference].iloc[0]}: "
                         f"{'; '.join(parts)}.")
    counts = verdicts["verdict"].value_counts()
    decided = int(counts.get(WIN, 0) + counts.get(LOSS, 0))
    if counts.get(ONE_SEED, 0) == len(verdicts):
        sentences.append("With one seed, none of these comparisons is decided.")
    else:
        sentences.append(f"{decided} of {len(verdicts)} comparisons are decided beyond the seeds' "
                         f"spread ({int(counts.get(WIN, 0))} better, {int(counts.get(LOSS, 0))} "
                         "worse).")
    return " ".join(sentences)


def run_findings(task: str, metrics: dict[str, dict[str, float]]) -> str:
    """Two sentences on one training run's test metrics: its F1 and ROC-AUCs per test set, then
    whether its scores find the mistake inside a video as well as they tell the videos apart."""
    scores = "; ".join(f"on the {domain} test set F1 {100 * m['F1']:.1f} %, frame ROC-AUC "
                       f"{100 * m['roc_auc']:.1f} % and video ROC-AUC {100 * m['video_roc_auc']:.1f} %"
                       for domain, m in metrics.items())
    text = f"Trained on {task} with one label a video, TIMID reaches {scores}."
    first = next(iter(metrics.values()))
    gap = 100 * (first["video_roc_auc"] - first["roc_auc"])
    if gap > 10:
        return text + (f" It tells mistake videos from normal ones better than it finds the "
                       f"mistake inside them ({gap:.0f} points between the two ROC-AUCs): "
                       "chapter 09 follows where the signal is lost.")
    return text + (f" Its frame and video ROC-AUCs lie within {abs(gap):.0f} points: where it "
                   "tells the videos apart, it also finds the mistake inside them.")


def shuffled_control(summary: pd.DataFrame, plain: str, shuffled: str,
                     metric: str = "roc_auc", chance: float = 0.5,
                     domain: str = "sim", scale: float = 100.0) -> pd.DataFrame:
    """Per task and configuration: ``metric`` on the plain and on the shuffled dataset.

    ``plain vs shuffled`` is the win rule between the two; ``shuffled vs chance``
    says whether the shuffled score is farther from ``chance`` than its spread
    (``at chance`` otherwise, ``one seed`` when there is no spread). Scores are shown times
    ``scale`` (percent).
    """
    rows = summary[(summary["metric"] == metric) & (summary["domain"] == domain)]
    keys = ["task", "model", "variant"]
    a = rows[rows["dataset"] == plain].set_index(keys)
    b = rows[rows["dataset"] == shuffled].set_index(keys)
    out = []
    for key in b.index.intersection(a.index):
        x, y = a.loc[key], b.loc[key]
        out.append(dict(zip(keys, key)) | {
            "plain": mean_std(x["mean"], x["std"], int(x["n"]), scale),
            "shuffled": mean_std(y["mean"], y["std"], int(y["n"]), scale),
            "plain vs shuffled": verdict(x, y), "shuffled vs chance": versus_chance(y, chance)})
    return pd.DataFrame(out)
