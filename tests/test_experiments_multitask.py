"""Chapter 08's logic: its grid, tables by hand, the prompt encoders, and one video under two rules."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from test_data import BACKBONE, ENCODER, make_feature_tree

from timid import paths
from timid.data import LoadedVideo
from timid.engine import Run, load, train
from timid.experiments import multitask as mt
from timid.experiments.grid import records_table
from timid.experiments.stats import aggregate
from timid.io import atomic_write_json
from timid.manifest import load_manifest
from timid.profiles import get_profile


def test_the_grid_shares_the_per_task_runs_and_adds_together_and_unseen():
    cells = mt.prompt_cells("default")
    assert {c.task for c in cells} == {"mutex", "ordering", "all", "all-but-mutex",
                                       "all-but-ordering"}
    seeds = get_profile("default").experiments.side_seeds  # no claim rests on chapter 08
    assert seeds < get_profile("default").experiments.seeds
    assert {c.seed for c in cells} == set(range(seeds)) and len(cells) == 5 * seeds
    assert {(c.model, c.variant) for c in cells} == {("timid", "full")}
    normal = {(c.model, c.variant) for c in mt.normal_only_cells("tiny")}
    assert normal == {("timid", "full"), ("lstm_ae", "default"), ("timid_pseudo", "mixed"),
                      ("timid_pseudo", "reorder"), ("timid_pseudo", "overlap")}
    default = {(c.model, c.variant) for c in mt.normal_only_cells("default")}
    assert default == {("timid", "full"), ("lstm_ae", "default"), ("timid_pseudo", "mixed")}


def test_a_synthesis_the_pseudo_model_lacks_is_an_error(monkeypatch):
    from dataclasses import replace

    from timid import profiles

    tiny = profiles.PROFILES["tiny"]
    monkeypatch.setitem(profiles.PROFILES, "tiny", replace(
        tiny, experiments=replace(tiny.experiments, synthesis=("shuffle",))))
    with pytest.raises(ValueError, match="no synthesis 'shuffle'"):
        mt.normal_only_cells("tiny")


def record(task, seed, test):
    cell = {"dataset": "d", "model": "timid", "variant": "full", "task": task, "seed": seed}
    return {"cell": cell, "test": test, "train_seconds": 1.0}


def scores(f1, auc):
    return {"F1": f1, "roc_auc": auc}


@pytest.fixture
def records():
    out = []
    for seed, (own, both, unseen) in enumerate([(0.50, 0.80, 0.55), (0.60, 0.82, 0.50)]):
        out.append(record("mutex", seed, {"sim": scores(own, 0.9), "shifted": scores(0.1, 0.6)}))
        out.append(record("ordering", seed, {"sim": scores(0.4, 0.90 + seed / 50)}))
        out.append(record("all", seed, {"sim/mutex": scores(both, 0.95),
                                        "sim/ordering": scores(0.41, 0.9),
                                        "sim": scores(0.6, 0.92)}))
        out.append(record("all-but-ordering", seed,
                          {"sim/ordering": scores(unseen, 0.50 + seed / 50)}))
    return out


def test_rows_say_how_the_run_learnt_and_which_task_was_tested(records):
    table = mt.by_task(records_table(records))
    found = set(table[table["metric"] == "F1"][["setting", "trained", "task", "domain"]]
                .itertuples(index=False, name=None))
    assert found == {("per task", "mutex", "mutex", "sim"), ("per task", "mutex", "mutex", "shifted"),
                     ("per task", "ordering", "ordering", "sim"),
                     ("together", "all", "mutex", "sim"), ("together", "all", "ordering", "sim"),
                     ("together", "all", "overall", "sim"),
                     ("unseen", "all-but-ordering", "ordering", "sim")}
    seconds = table[table["metric"] == "train_seconds"]
    assert sorted(zip(seconds["trained"], seconds["task"])) == sorted(
        [("mutex", "mutex"), ("ordering", "ordering"), ("all", "overall"),
         ("all-but-ordering", "ordering")] * 2)


def test_settings_against_the_per_task_model_by_hand(records):
    summary = mt.summarise(records)
    table = mt.prompt_comparison(summary, "F1").set_index("task")
    # mutex: per task 0.50, 0.60 (std 0.0707); together 0.80, 0.82 (std 0.0141): apart
    assert table.loc["mutex", "per task"] == "55.0 ± 7.1"
    assert table.loc["mutex", "together"] == "81.0 ± 1.4"
    assert table.loc["mutex", "together vs per task"] == "win"
    assert table.loc["mutex", "unseen"] == "-"
    assert table.loc["mutex", "unseen vs per task"] == "not measured"
    # ordering: unseen 0.55, 0.50 against per task 0.4, 0.4 (std 0): 0.525 - 0.4 > 0.035
    assert table.loc["ordering", "unseen"] == "52.5 ± 3.5"
    assert table.loc["ordering", "unseen vs per task"] == "win"
    assert "overall" not in table.index


def test_unseen_task_against_chance_and_its_own_model(records):
    table = mt.unseen_against_chance(mt.summarise(records), "roc_auc")
    assert table.to_dict("records") == [{
        "held-out task": "ordering", "unseen": "51.0 ± 1.4", "per-task model": "91.0 ± 1.4",
        "vs chance": "at chance", "vs per-task model": "loss"}]


def test_encoder_table_names_what_was_not_measured(records):
    table = mt.encoder_table({"minilm": mt.summarise(records)}, {"clip": "no weights"})
    assert table["prompt encoder"].tolist() == ["minilm", "clip"]
    assert table.iloc[1]["note"] == "not measured here: no weights"
    assert table.iloc[0]["note"] == "at chance"


def test_normal_only_against_weak_timid():
    rows = []
    for seed, (weak, ae, pseudo) in enumerate([(0.6, 0.1, 0.4), (0.62, 0.12, 0.6)]):
        for (model, variant), value in ((("timid", "full"), weak), (("lstm_ae", "default"), ae),
                                        (("timid_pseudo", "mixed"), pseudo)):
            rows.append(("d", model, variant, "mutex", seed, "sim", "F1", value))
    summary = aggregate(pd.DataFrame(rows, columns=["dataset", "model", "variant", "task",
                                                    "seed", "domain", "metric", "value"]))
    table = mt.normal_only_comparison(summary, "F1").set_index("normal only")
    assert table.loc["lstm_ae/default", "verdict"] == "loss"
    assert table.loc["timid_pseudo/mixed", "normal-only"] == "50.0 ± 14.1"
    # 0.61 - 0.50 = 0.11 is less than 0.141 + 0.014
    assert table.loc["timid_pseudo/mixed", "verdict"] == "within noise"
    assert table.loc["timid_pseudo/mixed", "weak TIMID"] == "61.0 ± 1.4"


def test_clip_is_not_measured_without_its_weights(tmp_path, monkeypatch):
    monkeypatch.setattr("huggingface_hub.constants.HF_HUB_CACHE", str(tmp_path / "hub"))
    reason = mt.encoder_unavailable("clip", "d", ("mutex",), tmp_path)
    assert "openai/clip-vit-base-patch16" in reason and "not in the Hugging Face cache" in reason
    assert mt.encoder_unavailable("minilm", "d", ("mutex",), tmp_path) is None
    path = paths.prompt_feature_path("d", "clip", "mutex", tmp_path)
    path.parent.mkdir(parents=True)
    np.save(path, np.zeros((2, 4), dtype=np.float32))
    assert mt.encoder_unavailable("clip", "d", ("mutex",), tmp_path) is None


# -- one video, two rules ------------------------------------------------------------------------
def frames_with(n, **spans):
    """Per frame, the propositions whose ``(start, stop)`` span covers it."""
    return [sorted(p for p, (a, b) in spans.items() if a <= i < b) for i in range(n)]


@pytest.fixture(scope="module")
def traced(tmp_path_factory):
    """make_feature_tree's two tasks with a trace per test execution, four of them planted."""
    root = tmp_path_factory.mktemp("traced")
    make_feature_tree(root, tasks=("mutex", "ordering"), dim=16, text_dim=8)
    planted = {  # mutex test executions: what they do
        "mutex-test-sim-00": dict(ball=(0, 10), lion=(10, 20)),      # both rules satisfied
        "mutex-test-sim-01": dict(lion=(0, 10), ball=(10, 20)),      # ordering broken, 10 frames
        "mutex-test-sim-02": dict(lion=(0, 30), ball=(20, 30)),      # both broken
        "mutex-test-sim-03": dict(ball=(0, 31), lion=(5, 31)),       # mutex broken, 26 frames
    }
    for episode in load_manifest("synth", root).select(split="test"):
        spans = planted.get(episode.id, dict(ball=(0, 10), lion=(10, 20)))
        atomic_write_json(paths.trace_path("synth", episode.id, root),
                          {"n_frames": episode.n_frames,
                           "propositions": frames_with(episode.n_frames, **spans)})
    model = train(Run("synth", "all", profile="tiny", backbone=BACKBONE, prompt_encoder=ENCODER,
                      settings={"epochs": 1}),
                  out=root / "all", data_root=root, progress=False)
    return root, load(model.best_checkpoint)


def test_executions_judged_apart_by_the_two_rules(traced):
    root, _ = traced
    found = {e.id: (s, labels) for e, s, labels in mt.split_by_rules("synth", ("mutex", "ordering"), root)}
    assert {key: s for key, (s, _) in found.items()} == {
        "mutex-test-sim-01": {"mutex": True, "ordering": False},
        "mutex-test-sim-03": {"mutex": False, "ordering": True}}
    for satisfied, labels in found.values():  # a rule the execution breaks has mistake frames
        assert {t: not labels[t].any() for t in labels} == satisfied


def test_the_video_is_scored_under_each_rule_with_labels_from_its_trace(traced):
    root, module = traced
    example = mt.two_rules(module, "synth", ("mutex", "ordering"), root)
    assert example.key == "mutex-test-sim-03__top" and example.own_task == "mutex"
    n = len(example.labels["mutex"])
    expected = np.zeros(n, dtype=np.uint8)
    expected[5:31] = 1
    np.testing.assert_array_equal(example.labels["mutex"], expected)
    assert example.labels["ordering"].sum() == 0
    features = np.load(paths.feature_path("synth", BACKBONE, "mutex-test-sim-03", "top", root))
    for task in ("mutex", "ordering"):
        segments = module.score_video(LoadedVideo("v", 0, features, task=task))
        np.testing.assert_allclose(example.scores[task], np.repeat(segments, 16)[:n])
    assert not np.allclose(example.scores["mutex"], example.scores["ordering"])


def test_no_video_judged_apart_gives_none(traced, tmp_path):
    root, module = traced
    assert mt.two_rules(module, "synth", ("mutex",), root) is None
