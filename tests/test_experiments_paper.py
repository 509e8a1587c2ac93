"""The paper's tables as quoted, and its claims decided on a tidy table of our runs."""

from __future__ import annotations

import pandas as pd
import pytest

from timid.experiments.grid import records_table
from timid.experiments.paper import claims, domain_drop, table_i, table_ii, table_iii


def test_quoted_tables_hold_the_papers_numbers():
    one = table_i().set_index(["data", "model"])
    assert one.loc[("mutex", "TIMID"), "F1"] == 49.1
    assert one.loc[("ordering", "PEL4VAD"), "AP"] == 24.15
    assert table_ii().set_index("model").loc["TIMID", "F1"] == 26.76
    assert table_iii().set_index(["data", "model"]).loc[("ordering", "Temporal Only"), "F1"] == 38.93


def runs(f1: dict[tuple[str, str, str], list[float]], shifted: dict | None = None) -> pd.DataFrame:
    records = []
    for (model, variant, task), values in f1.items():
        for seed, value in enumerate(values):
            test = {"sim": {"F1": value}}
            if shifted and (model, variant, task) in shifted:
                test["shifted"] = {"F1": shifted[(model, variant, task)][seed]}
            records.append({"cell": {"dataset": "d", "model": model, "variant": variant,
                                     "task": task, "seed": seed}, "test": test,
                            "train_seconds": 1.0})
    return records_table(records)


def test_domain_drop_is_sim_minus_shifted_per_seed():
    table = runs({("timid", "full", "mutex"): [0.6, 0.5]},
                 {("timid", "full", "mutex"): [0.4, 0.45]})
    drop = domain_drop(table)
    assert drop["value"].tolist() == pytest.approx([0.2, 0.05])
    assert set(drop["domain"]) == {"drop"}


STRONG = [0.60, 0.62, 0.61]
WEAK = [0.40, 0.42, 0.41]


def test_claims_are_confirmed_only_by_wins_beyond_the_spread():
    f1 = {}
    for task in ("mutex", "ordering"):
        f1[("timid", "full", task)] = STRONG
        f1[("pel4vad", "default", task)] = WEAK
        f1[("lstm_ae", "default", task)] = WEAK
        f1[("timid", "semantic_only", task)] = WEAK
        f1[("timid", "temporal_only", task)] = [0.59, 0.63, 0.61]  # within noise of full
    outcome = claims(runs(f1)).set_index("claim")["outcome"]
    assert outcome["TIMID beats PEL4VAD and the auto-encoder on both tasks"] == "confirmed"
    assert outcome["The full model has the best F1 of the ablation"] == "not confirmed"
    shifted = outcome["Zero-shot on the other domain TIMID keeps the best F1 (ours: the shifted "
                      "simulated domain, a stand-in for the real videos)"]
    assert shifted == "not confirmed (not measured)"


def test_one_seed_never_confirms_a_claim():
    f1 = {(m, v, t): [s] for t in ("mutex", "ordering")
          for m, v, s in (("timid", "full", 0.9), ("pel4vad", "default", 0.1),
                          ("lstm_ae", "default", 0.1))}
    row = claims(runs(f1)).iloc[0]
    assert row["outcome"] == "not confirmed (one seed)"
    assert "90.0 vs pel4vad/default 10.0" in row["ours (F1 %, mean ± std over seeds)"]


def test_beside_puts_the_papers_number_beside_ours_and_says_why_ours_is_missing():
    from timid.experiments.paper import beside
    from timid.experiments.stats import aggregate

    table = runs({("timid", "full", "mutex"): [0.59, 0.61], ("timid", "full", "ordering"): [0.5, 0.5]})
    quoted = beside(table_i(), aggregate(table), reasons={("qwen2_5_vl", "zero_shot"): "no GPU"})
    rows = quoted.set_index(["data", "model"])
    assert rows.loc[("mutex", "TIMID"), "F1 paper"] == "49.10"
    assert rows.loc[("mutex", "TIMID"), "F1 ours"] == "60.0 ± 1.4"
    assert rows.loc[("mutex", "Qwen 2.5"), "note"] == "no GPU"
    assert (rows.loc[("mutex", "Qwen 2.5"), "AP paper"], rows.loc[("mutex", "Qwen 2.5"), "AP ours"]) == ("35.60", "-")
    assert rows.loc[("Bridge", "TIMID"), "note"] == "no such data here"
    real = beside(table_ii(), aggregate(table), domain="sim")
    assert list(real["our task"].unique()) == ["mutex", "ordering"]


def test_beside_puts_our_arm_stand_in_in_the_bridge_rows_and_says_it_is_not_bridge():
    from timid.experiments.paper import STAND_IN_NOTE, STAND_INS, beside
    from timid.experiments.stats import aggregate

    table = records_table([{"cell": {"dataset": d, "model": "timid", "variant": "full", "task": task, "seed": seed},
                            "test": {"sim": {"AP": 0.5, "AR": 0.25, "F1": f1}}, "train_seconds": 1.0}
                           for d, task, f1s in (("d-arm", "grasp", [0.3, 0.5]), ("d", "mutex", [0.6, 0.6]))
                           for seed, f1 in enumerate(f1s)])
    rows = beside(table_i(), aggregate(table), stand_ins=STAND_INS).set_index(["data", "model"])
    assert rows.loc[("Bridge", "TIMID"), "our task"] == "grasp"
    assert rows.loc[("Bridge", "TIMID"), "F1 ours"] == "40.0 ± 14.1"
    assert rows.loc[("Bridge", "TIMID"), "AR ours"] == "25.0 ± 0.0"
    assert rows.loc[("Bridge", "TIMID"), "note"] == STAND_IN_NOTE
    assert rows.loc[("Bridge", "PEL4VAD"), "note"] == "not measured"  # a missing number says so
    assert rows.loc[("mutex", "TIMID"), "note"] == ""


def test_the_bridge_stand_in_is_the_arm_task():
    from timid.experiments.paper import STAND_INS
    from timid.sim.arm.jobs import TASK

    assert STAND_INS == {"Bridge": TASK} and TASK == "grasp"


def test_differences_name_bridge_and_our_arm_with_its_counts():
    from types import SimpleNamespace

    from timid.experiments.paper import differences

    def episode(task, label, split):
        return SimpleNamespace(task=task, domain="sim", label=label, split=split, views=("a", "b", "c"))

    robots = SimpleNamespace(episodes=[episode("mutex", 0, "train")])
    arm = SimpleNamespace(name="tiny-arm", episodes=[episode("grasp", 0, "train"), episode("grasp", 1, "train"),
                                                     episode("grasp", 1, "test"), episode("grasp", 0, "test"),
                                                     episode("grasp", 1, "test")])
    text = differences("tiny", robots, arm)
    bridge = next(line for line in text.splitlines() if "Bridge" in line)
    assert "BridgeData V2" in bridge and "1000 episodes" in bridge and "by hand" in bridge
    assert "`tiny-arm`" in bridge and "5 episodes (3 with a planted mistake; 3 test, 2 of them mistakes)" in bridge
    assert "in 3 views" in bridge and "simulated contacts" in bridge
    assert "not generated" in next(line for line in differences("tiny", robots).splitlines() if "Bridge" in line)


def test_the_bridge_claim_is_decided_on_the_arm_only_when_it_is_given():
    f1 = {(m, v, t): values for t in ("mutex", "ordering", "grasp")
          for m, v, values in (("timid", "full", STRONG), ("pel4vad", "default", WEAK),
                               ("lstm_ae", "default", WEAK if t != "grasp" else [0.6, 0.7, 0.5]))}
    table = runs(f1)
    bridge = "On Bridge TIMID beats PEL4VAD and the auto-encoder (ours: the simulated arm, a stand-in, not Bridge)"
    assert bridge not in set(claims(table)["claim"])
    row = claims(table, dataset="d", arm_dataset="d").set_index("claim").loc[bridge]
    assert row["outcome"] == "not confirmed"  # the auto-encoder is within noise on the arm
    assert row["paper"] == "Table I: Bridge F1 40.22 vs 13.33 / 8.67"
    numbers = row["ours (F1 %, mean ± std over seeds)"]
    assert "grasp: timid/full 61.0 ± 1.0 vs pel4vad/default 41.0 ± 1.0 [win]" in numbers


def test_with_the_runs_folder_each_comparison_is_a_paired_bootstrap_interval(tmp_path):
    import numpy as np
    from test_bootstrap import videos

    from timid.engine import TEST_SCORES
    from timid.experiments.grid import Cell
    from timid.io import atomic_write_json

    f1, skills = {}, {}
    for task in ("mutex", "ordering"):
        for config, skill in ((("timid", "full"), 0.9), (("pel4vad", "default"), 0.0),
                              (("lstm_ae", "default"), 0.0)):
            f1[(*config, task)] = STRONG if config[0] == "timid" else WEAK
            skills[(*config, task)] = skill
    # the auto-encoder on mutex scores exactly as TIMID does: the win rule on the table's
    # numbers would call TIMID's win, the paired comparison of the same scores cannot
    skills[("lstm_ae", "default", "mutex")] = 0.9
    for (model, variant, task), skill in skills.items():
        for seed in range(3):
            scored = videos(np.random.default_rng(seed), 24, skill=skill)
            atomic_write_json(Cell("d", model, variant, task, seed).run_dir(tmp_path) / TEST_SCORES,
                              {"sim": scored})
    row = claims(runs(f1), dataset="d", runs=tmp_path).iloc[0]
    numbers = row["ours (F1 %, mean ± std over seeds, paired difference [95 % bootstrap interval])"]
    assert row["outcome"] == "not confirmed"
    assert "mutex: timid/full 61.0 ± 1.0 vs lstm_ae/default 41.0 ± 1.0, difference +0.0 " \
           "[+0.0, +0.0] [within noise]" in numbers
    assert numbers.count("[win]") == 3
    with pytest.raises(ValueError, match="compares F1"):
        claims(runs(f1), dataset="d", runs=tmp_path, metric="AP")


def test_the_summary_line_counts_the_confirmed_claims():
    from timid.experiments.paper import claims_summary

    checklist = pd.DataFrame({"outcome": ["confirmed", "not confirmed", "not confirmed (one seed)"]})
    assert claims_summary(checklist, "tiny").startswith("**1 of 3 claims of the paper confirmed**")


def test_by_metric_pairs_paper_and_ours_under_each_metric_with_notes_as_footnotes():
    from timid.experiments.paper import beside, by_metric
    from timid.experiments.stats import aggregate

    table = runs({("timid", "full", "mutex"): [0.59, 0.61]})
    quoted = beside(table_i(), aggregate(table), reasons={("qwen2_5_vl", "zero_shot"): "no GPU"})
    shown, notes = by_metric(quoted, ["data", "our task", "model"])
    assert list(shown.columns) == [("AP", "paper"), ("AP", "ours"), ("AR", "paper"),
                                   ("AR", "ours"), ("F1", "paper"), ("F1", "ours"), ("", "note")]
    assert shown.loc[("mutex", "mutex", "TIMID"), ("F1", "ours")] == "60.0 ± 1.4"
    footnotes = dict(line.split(". ", 1) for line in notes.splitlines())
    marks = {mark.strip("[]") for mark in shown[("", "note")] if mark}
    assert set(footnotes) == marks and footnotes["1"]
    assert footnotes[shown.loc[("mutex", "mutex", "Qwen 2.5"), ("", "note")].strip("[]")] == "no GPU"
