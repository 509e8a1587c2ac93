"""The paper's published numbers (quoted, never mixed with ours) and its claims checked on ours.

Tables I-III of Gallego et al., "TIMID: Time-Dependent Mistake Detection in
Videos of Robot Executions" (AP, AR and F1 in percent; Table I's inference time
of the whole test set in minutes on an RTX 5090). Each row names the model of
this project it corresponds to (``None`` where nothing here corresponds).
:func:`claims` decides each claim of the paper on a tidy table of our runs
(:mod:`timid.experiments.grid`): by the paired bootstrap of :mod:`timid.experiments.bootstrap`
over the runs' test executions and seeds when their folder is given, else by the win rule of
:mod:`timid.experiments.stats`.
"""

from __future__ import annotations

import os

import pandas as pd

from timid.experiments.stats import LOSS, ONE_SEED, WIN, aggregate, mean_std, verdict

#: The paper's model name -> our (model, variant).
MODELS = {
    "Auto-Encoder": ("lstm_ae", "default"),
    "Qwen 2.5": ("qwen2_5_vl", "zero_shot"),
    "Qwen 2.5 (ft)": ("qwen2_5_vl", "finetuned"),
    "PEL4VAD": ("pel4vad", "default"),
    "TIMID": ("timid", "full"),
    "Semantic Only": ("timid", "semantic_only"),
    "Temporal Only": ("timid", "temporal_only"),
}

_TABLE_I = [  # data, model, AP, AR, F1, inference minutes
    ("Bridge", "Auto-Encoder", 9.33, 8.09, 8.67, 1.16),
    ("Bridge", "Qwen 2.5", 58.21, 29.8, 39.42, 119.7),
    ("Bridge", "Qwen 2.5 (ft)", 59.50, 44.87, 51.16, 100.3),
    ("Bridge", "PEL4VAD", 10.18, 19.29, 13.33, 0.02),
    ("Bridge", "TIMID", 49.72, 33.77, 40.22, 0.02),
    ("mutex", "Auto-Encoder", 37.55, 10.90, 16.89, 0.63),
    ("mutex", "Qwen 2.5", 35.60, 22.71, 27.37, 423.6),
    ("mutex", "Qwen 2.5 (ft)", 41.48, 24.41, 30.73, 473.2),
    ("mutex", "PEL4VAD", 64.43, 35.20, 45.53, 0.03),
    ("mutex", "TIMID", 76.83, 35.89, 49.1, 0.02),
    ("ordering", "Auto-Encoder", 11.80, 5.04, 7.06, 0.02),
    ("ordering", "Qwen 2.5", 28.92, 7.46, 11.86, 403.5),
    ("ordering", "Qwen 2.5 (ft)", 17.44, 11.81, 14.08, 409.5),
    ("ordering", "PEL4VAD", 24.15, 15.55, 18.92, 0.01),
    ("ordering", "TIMID", 48.71, 36.89, 41.98, 0.02),
]
_TABLE_II = [  # eight real robot videos, models trained on simulation only
    ("Auto-Encoder", 16.15, 9.14, 11.67),
    ("PEL4VAD", 12.69, 19.99, 15.53),
    ("Qwen 2.5", 14.47, 12.05, 13.15),
    ("Qwen 2.5 (ft)", 16.08, 11.17, 13.18),
    ("TIMID", 45.94, 18.88, 26.76),
]
_TABLE_III = [
    ("Bridge", "TIMID", 49.72, 33.77, 40.22),
    ("Bridge", "Semantic Only", 30.70, 29.87, 30.28),
    ("Bridge", "Temporal Only", 33.13, 34.69, 33.89),
    ("mutex", "TIMID", 76.83, 35.89, 49.1),
    ("mutex", "Semantic Only", 68.31, 24.12, 35.65),
    ("mutex", "Temporal Only", 52.59, 24.74, 33.65),
    ("ordering", "TIMID", 48.71, 36.89, 41.98),
    ("ordering", "Semantic Only", 26.94, 27.97, 27.45),
    ("ordering", "Temporal Only", 55.66, 31.13, 38.93),
]


def table_i() -> pd.DataFrame:
    """Table I, mistake detection (Bridge, mutex, ordering)."""
    return pd.DataFrame(_TABLE_I, columns=["data", "model", "AP", "AR", "F1", "inference (min)"])


def table_ii() -> pd.DataFrame:
    """Table II, zero-shot on the eight real videos (the paper does not name their task)."""
    return pd.DataFrame(_TABLE_II, columns=["model", "AP", "AR", "F1"])


def table_iii() -> pd.DataFrame:
    """Table III, the ablation of the two modules."""
    return pd.DataFrame(_TABLE_III, columns=["data", "model", "AP", "AR", "F1"])


#: The paper's data -> our task that stands in for it (not the same data): Bridge's real
#: BridgeData V2 videos -> the simulated robot arm's ``grasp`` (:mod:`timid.sim.arm`).
STAND_INS = {"Bridge": "grasp"}
STAND_IN_NOTE = "ours: the simulated PyBullet arm, a stand-in, not BridgeData V2"


def beside(quoted: pd.DataFrame, summary: pd.DataFrame, domain: str = "sim",
           reasons: dict[tuple[str, str], str] | None = None,
           stand_ins: dict[str, str] | None = None) -> pd.DataFrame:
    """A quoted table next to ours: per metric a ``"<metric> paper"`` and a ``"<metric> ours"``
    column (percent, ours mean ± std; :func:`by_metric` shows them paired under each metric).

    A quoted row with a ``data`` column is matched to our task of that name, or to the
    task ``stand_ins`` names for it (its note then says so); a table without one
    (Table II) is matched to every task we ran. Where we have no number, ours is ``-``
    and the ``note`` says why: no such data here, or ``reasons[(model, variant)]``,
    or not measured.
    """
    reasons, stand_ins = reasons or {}, stand_ins or {}
    tasks = list(dict.fromkeys(summary["task"]))
    out = []
    for row in quoted.to_dict("records"):
        model, variant = MODELS[row["model"]]
        for task in [stand_ins.get(row["data"], row["data"])] if "data" in row else tasks:
            line = {"data": row.get("data", "real videos"),
                    "our task": task if task in tasks else "-",
                    "model": row["model"], "our model": f"{model}/{variant}"}
            note = ""
            for metric in ("AP", "AR", "F1"):
                found = _row(summary, model, variant, task, domain, metric)
                if task not in tasks:
                    note = "no such data here"
                elif found is None:
                    note = reasons.get((model, variant), "not measured")
                line[f"{metric} paper"] = f"{row[metric]:.2f}"
                line[f"{metric} ours"] = "-" if found is None else _text(found)
            if row.get("data") in stand_ins and not note:
                note = STAND_IN_NOTE
            out.append(line | {"note": note})
    return pd.DataFrame(out)


def by_metric(table: pd.DataFrame, index: list[str]) -> tuple[pd.DataFrame, str]:
    """:func:`beside`'s table to read: ``index`` as rows, ``paper`` and ``ours`` paired under
    each metric, each note a footnote mark (``[k]``); and the footnotes, as Markdown."""
    notes = list(dict.fromkeys(n for n in table["note"] if n))
    shown = table.drop(columns=["our model"]).assign(
        note=[f"[{notes.index(n) + 1}]" if n else "" for n in table["note"]]).set_index(index)
    shown.columns = pd.MultiIndex.from_tuples(
        [tuple(c.rsplit(" ", 1)) if c.endswith((" paper", " ours")) else ("", c)
         for c in shown.columns])
    return shown, "\n".join(f"{k}. {note}" for k, note in enumerate(notes, start=1))


def arm_difference(arm) -> str:
    """The Bridge line of :func:`differences`: BridgeData V2 against our simulated arm
    (``arm``: its manifest; ``None`` when it was not generated)."""
    paper = ("- **Bridge → a simulated arm.** The paper: BridgeData V2, real videos of a robot "
             "arm in kitchens, its first 1000 episodes labelled by hand on grabbing the food, "
             "20 % test. ")
    if arm is None:
        return paper + "Ours: none (the arm dataset was not generated); the Bridge rows are the paper's only."
    test = [ep for ep in arm.episodes if ep.split == "test"]
    views = len(arm.episodes[0].views) if arm.episodes else 0
    return paper + (
        f"Ours: `{arm.name}`, a PyBullet Franka Panda picking a food cube into a bowl, "
        f"{len(arm.episodes)} episodes ({sum(ep.label for ep in arm.episodes)} with a planted "
        f"mistake; {len(test)} test, {sum(ep.label for ep in test)} of them mistakes) in {views} "
        "views, frame labels from the simulated contacts (`due & !held`), not by hand. Our arm "
        "numbers stand beside the paper's Bridge numbers; they measure other data.")


def differences(profile: str, manifest, arm=None) -> str:
    """What differs between the paper's setup and this run, as a Markdown list with our counts
    (``arm``: the manifest of the profile's arm dataset, when there is one)."""
    from timid.profiles import get_profile

    chosen = get_profile(profile)
    videos: dict[tuple[str, str], int] = {}
    for episode in manifest.episodes:
        key = (episode.task, episode.domain)
        videos[key] = videos.get(key, 0) + len(episode.views)
    ours = ", ".join(f"{n} {domain} videos of {task}" for (task, domain), n in sorted(videos.items()))
    train = chosen.train
    return "\n".join([
        "- **Data.** The paper: Gazebo with ROS 2 navigation, about 507 mutex and 438 ordering "
        "simulated videos (three views per execution), 80 % train / 20 % test, and 8 real robot "
        f"videos. Ours: PyBullet, profile `{profile}`: {ours}.",
        "- **No real videos.** The paper's Table II is measured on real footage; our zero-shot test "
        "is the *shifted* rendered domain, a proxy that is not real video.",
        arm_difference(arm),
        f"- **Backbone.** The paper: I3D (1024-d, ten crops). Ours: `{chosen.features.backbone}`, "
        f"{chosen.features.crops} crop(s), {chosen.features.frames_per_segment} frames per "
        "segment.",
        f"- **Prompt encoder.** The paper: CLIP text features. Ours: "
        f"`{chosen.features.prompt_encoder}`.",
        f"- **Training.** The authors' release: 50 epochs, lr 5e-5, dropout 0.2, batch 12. Ours "
        f"({profile}): {train.epochs} epochs, lr {train.lr:g}, dropout {train.dropout:g}, batch "
        f"{train.batch_size}.",
        "- **Checkpoint.** The paper does not say how its checkpoint was chosen; the authors' "
        "release trains 50 epochs and keeps the epoch of the best score on its test split. Ours "
        "is chosen on a validation split carved from the training data and scored once on test.",
        f"- **Seeds.** Our numbers are mean ± standard deviation over {chosen.experiments.seeds} "
        "training seed(s) on one generated dataset; the paper reports single numbers.",
    ])


def domain_drop(table: pd.DataFrame, metric: str = "F1", source: str = "sim",
                target: str = "shifted") -> pd.DataFrame:
    """Per seed, ``metric`` on ``source`` minus on ``target``: rows with ``domain="drop"``."""
    picked = table[(table["metric"] == metric) & table["domain"].isin([source, target])]
    keys = ["dataset", "model", "variant", "task", "seed"]
    wide = picked.pivot_table(index=keys, columns="domain", values="value")
    if wide.empty or not {source, target} <= set(wide.columns):
        return pd.DataFrame(columns=table.columns)
    drop = (wide[source] - wide[target]).dropna().rename("value").reset_index()
    return drop.assign(domain="drop", metric=metric)[list(table.columns)]


def _row(summary: pd.DataFrame, model: str, variant: str, task: str, domain: str,
         metric: str):
    hit = summary[(summary["model"] == model) & (summary["variant"] == variant)
                  & (summary["task"] == task) & (summary["domain"] == domain)
                  & (summary["metric"] == metric)]
    return None if hit.empty else hit.iloc[0]


def _text(row) -> str:
    return mean_std(row["mean"], row["std"], int(row["n"]), 100.0)


def paired_f1(table: pd.DataFrame, runs: str | os.PathLike):
    """A comparison of two configurations' F1 by the paired bootstrap over the test
    executions and seeds of their runs under ``runs`` (the seeds both have in ``table``):
    ``compare(dataset, a, b, task, domain, higher_is_better)`` gives its result
    (:func:`timid.experiments.bootstrap.paired_difference`); the domain ``drop`` compares
    simulated minus shifted F1."""
    from timid.experiments.bootstrap import load_counts, paired_difference
    from timid.experiments.grid import Cell

    def seeds(dataset, config, task):
        rows = table[(table["dataset"] == dataset) & (table["model"] == config[0])
                     & (table["variant"] == config[1]) & (table["task"] == task)]
        return set(rows["seed"])

    def compare(dataset, a, b, task, domain, higher_is_better):
        shared = sorted(seeds(dataset, a, task) & seeds(dataset, b, task))

        def counts(config, test_set):
            return load_counts([Cell(dataset, *config, task, s).run_dir(runs) for s in shared],
                               test_set)

        sets = [("sim", 1.0), ("shifted", -1.0)] if domain == "drop" else [(domain, 1.0)]
        return paired_difference([(counts(a, name), counts(b, name), weight)
                                  for name, weight in sets], higher_is_better)

    return compare


def _compare(summary, a, b, task, domain, metric, higher_is_better=True, paired=None,
             dataset=None):
    """One comparison: (verdict, the numbers that decide it); by ``paired`` (:func:`paired_f1`
    on ``dataset``) when given, else by the win rule."""
    ra, rb = _row(summary, *a, task, domain, metric), _row(summary, *b, task, domain, metric)
    if ra is None or rb is None:
        missing = "/".join(a if ra is None else b)
        return "not measured", f"{task}: {missing} not measured"
    numbers = f"{task}: {'/'.join(a)} {_text(ra)} vs {'/'.join(b)} {_text(rb)}"
    if paired is None:
        return verdict(ra, rb, higher_is_better), numbers
    found = paired(dataset, a, b, task, domain, higher_is_better)
    return found["verdict"], (f"{numbers}, difference {100 * found['difference']:+.1f} "
                              f"[{100 * found['low']:+.1f}, {100 * found['high']:+.1f}]")


def _decide(comparisons: list[tuple[str, str]]) -> tuple[str, str]:
    outcomes = [c[0] for c in comparisons]
    if all(o == WIN for o in outcomes):
        outcome = "confirmed"
    elif any(o in (ONE_SEED, "not measured") for o in outcomes) and LOSS not in outcomes:
        outcome = "not confirmed (" + ", ".join(sorted({o for o in outcomes if o != WIN})) + ")"
    else:
        outcome = "not confirmed"
    return outcome, "; ".join(f"{text} [{o}]" for o, text in comparisons)


def claims(table: pd.DataFrame, tasks: tuple[str, ...] = ("mutex", "ordering"),
           baselines: tuple[str, ...] = ("pel4vad", "lstm_ae"), baseline_variant: str = "default",
           metric: str = "F1", dataset: str | None = None,
           arm_dataset: str | None = None, runs: str | os.PathLike | None = None) -> pd.DataFrame:
    """Each claim of the paper, decided on our tidy ``table`` (one ``dataset``): with ``runs``
    (the cells' folder) by the paired bootstrap of F1 (:func:`paired_f1`; ``metric`` must be
    F1), else by the win rule. With ``arm_dataset`` (our simulated arm) its Bridge claim is
    decided on that stand-in too."""
    if dataset is not None:
        table = table[table["dataset"].isin([dataset, arm_dataset])]
    if runs is not None and metric != "F1":
        raise ValueError(f"the paired bootstrap compares F1, not {metric}")
    summary = aggregate(pd.concat([table, domain_drop(table, metric)], ignore_index=True))
    paired = None if runs is None else paired_f1(table, runs)
    timid = ("timid", "full")
    rows = []
    what = ("F1 %, mean ± std over seeds" + (", paired difference [95 % bootstrap interval]"
                                             if paired else ""))

    def claim(text, paper, comparisons):
        outcome, numbers = _decide(comparisons)
        rows.append({"claim": text, "paper": paper, f"ours ({what})": numbers,
                     "outcome": outcome})

    def compare(a, b, task, domain="sim", higher_is_better=True):
        on = arm_dataset if task == STAND_INS.get("Bridge") else dataset
        return _compare(summary, a, b, task, domain, metric, higher_is_better, paired, on)

    claim("TIMID beats PEL4VAD and the auto-encoder on both tasks",
          "Table I: F1 49.1 vs 45.53 / 16.89 (mutex), 41.98 vs 18.92 / 7.06 (ordering)",
          [compare(timid, (b, baseline_variant), t) for t in tasks for b in baselines])
    claim("The full model has the best F1 of the ablation",
          "Table III: 49.1 vs 35.65 / 33.65 (mutex), 41.98 vs 27.45 / 38.93 (ordering)",
          [compare(timid, ("timid", v), t) for t in tasks for v in ("semantic_only", "temporal_only")])
    claim("Temporal-only beats semantic-only on ordering, semantic-only beats temporal-only "
          "on mutex", "Table III: ordering 38.93 vs 27.45; mutex 35.65 vs 33.65",
          [compare(("timid", "temporal_only"), ("timid", "semantic_only"), "ordering"),
           compare(("timid", "semantic_only"), ("timid", "temporal_only"), "mutex")])
    if arm_dataset is not None:
        claim("On Bridge TIMID beats PEL4VAD and the auto-encoder (ours: the simulated arm, "
              "a stand-in, not Bridge)", "Table I: Bridge F1 40.22 vs 13.33 / 8.67",
              [compare(timid, (b, baseline_variant), STAND_INS["Bridge"]) for b in baselines])
    claim("Zero-shot on the other domain TIMID keeps the best F1 (ours: the shifted "
          "simulated domain, a stand-in for the real videos)",
          "Table II: on real videos F1 26.76 vs 15.53 / 11.67",
          [compare(timid, (b, baseline_variant), t, "shifted") for t in tasks for b in baselines])
    return pd.DataFrame(rows)


def claims_summary(checklist: pd.DataFrame, profile: str) -> str:
    """One line for the top of the results page: how many of the claims were confirmed."""
    confirmed = int((checklist["outcome"] == "confirmed").sum())
    return (f"**{confirmed} of {len(checklist)} claims of the paper confirmed** on our data at the "
            f"`{profile}` profile (each claim and its intervals at the end of this page).")
