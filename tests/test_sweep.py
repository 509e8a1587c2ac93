"""`timid sweep`: a grid over seeds scored on validation only, saved, read back when finished."""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest
from test_data import BACKBONE, ENCODER, make_feature_tree

import timid.engine as engine
from timid.cli import main
from timid.commands.sweep import parse_grid
from timid.data import LoadedVideo, load_training_data
from timid.errors import TimidError
from timid.experiments import sweep as sweep_module
from timid.experiments.sweep import best_point, summary, sweep
from timid.metrics import VideoScores, paper_metrics, video_metrics

OPTIONS = dict(epochs=2, backbone=BACKBONE, prompt_encoder=ENCODER)


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    root = tmp_path_factory.mktemp("sweep")
    make_feature_tree(root, dim=16, text_dim=8)
    with pytest.MonkeyPatch.context() as patch:
        def no_test(*args, **kwargs):
            raise AssertionError("the sweep read the test split")

        patch.setattr(engine, "evaluate_tests", no_test)
        table = sweep("synth", ["mutex"], {"lr": [1e-3, 1e-2]}, [0, 1], out=root / "sw",
                      profile="tiny", data_root=root, progress=False, **OPTIONS)
    return root, table


def test_every_point_seed_and_selection_has_every_metric(swept):
    root, table = swept
    assert len(table) == 2 * 2 * 2 * 4  # lr values x seeds x (best, last) x metrics
    assert set(table["metric"]) == {"val_bce", "val_auc", "val_sufficiency", "val_f1"}
    assert set(table["checkpoint"]) == {"best", "last"}
    saved = pd.read_csv(root / "sw" / "sweep.csv")
    assert saved["value"].tolist() == pytest.approx(table["value"].tolist())
    ranked = summary(table, ["lr"])
    assert len(ranked) == 4 and (ranked["seeds"] == 2).all()
    assert ranked["val_f1_mean"].is_monotonic_decreasing  # the validation F1 chooses
    assert best_point(ranked, ["lr"])["val_f1_mean"].item() == ranked["val_f1_mean"].max()
    assert (root / "sw" / "summary.csv").is_file()
    assert len(best_point(ranked, ["lr"])) == 1


def test_validation_metrics_match_numpy(swept):
    root, table = swept
    module = engine.load(root / "sw" / "mutex" / "timid" / "full_lr0.001" / "seed1" /
                         "checkpoints" / "last.ckpt")
    val = load_training_data("synth", "mutex", BACKBONE, ENCODER, root).val
    top = np.array([module.score_video(item).max() for item in val])
    labels = np.array([item.label for item in val])
    bce = -np.mean(labels * np.log(top) + (1 - labels) * np.log(1 - top))
    row = table[(table["lr"] == 1e-3) & (table["seed"] == 1) & (table["checkpoint"] == "last")]
    assert row.set_index("metric")["value"]["val_bce"] == pytest.approx(bce, rel=1e-5)
    pairs = [(a, b) for a in top[labels == 1] for b in top[labels == 0]]
    auc = np.mean([1.0 if a > b else 0.5 if a == b else 0.0 for a, b in pairs])
    assert row.set_index("metric")["value"]["val_auc"] == pytest.approx(auc)
    # sufficiency: the mistake videos whose flagged segments, played alone, still score >= 0.5
    kept = [LoadedVideo.of(item) for item in val if item.label]
    sufficient = []
    for item in kept:
        flagged = np.flatnonzero(module.score_video(item) >= 0.5)
        clip = item.features[:, flagged] if item.features.ndim == 3 else item.features[flagged]
        sufficient.append(len(flagged) > 0 and module.score_video(
            dataclasses.replace(item, features=clip)).max() >= 0.5)
    assert row.set_index("metric")["value"]["val_sufficiency"] == pytest.approx(np.mean(sufficient))
    # the paper's F1 on the validation segments, against their frame labels
    scores = [module.score_video(item) for item in val]
    truth = [VideoScores(item.key, item.label, p, item.load_frame_labels()).segment_ground_truth()
             for item, p in zip(val, scores)]
    f1 = paper_metrics(np.concatenate(scores), np.concatenate(truth))["F1"]
    assert row.set_index("metric")["value"]["val_f1"] == pytest.approx(f1)


def test_video_metrics_by_hand():
    videos = [VideoScores("a", 1, np.array([0.2, 0.8]), None), VideoScores("b", 0, np.array([0.5]), None)]
    found = video_metrics(videos)
    assert found["video_bce"] == pytest.approx(-(np.log(0.8) + np.log(0.5)) / 2)
    assert found["video_roc_auc"] == pytest.approx(1.0)


def sweep_again_without_training(monkeypatch, root, out):
    """The swept grid run again over ``out``, with training made an error."""
    def must_not_train(*args, **kwargs):
        raise AssertionError("a finished run was trained again")

    monkeypatch.setattr(engine, "train", must_not_train)
    return sweep("synth", ["mutex"], {"lr": [1e-3, 1e-2]}, [0, 1], out=out, profile="tiny",
                 data_root=root, progress=False, **OPTIONS)


def test_a_finished_sweep_is_read_back(swept, monkeypatch):
    root, table = swept
    pd.testing.assert_frame_equal(sweep_again_without_training(monkeypatch, root, root / "sw"), table)


def test_a_record_of_older_code_is_scored_again_without_training(swept, tmp_path, monkeypatch):
    import shutil

    from timid.io import atomic_write_json, read_json

    root, table = swept
    shutil.copytree(root / "sw", tmp_path / "sw")
    record = tmp_path / "sw" / "mutex" / "timid" / "full_lr0.001" / "seed0" / "validation.json"
    old = read_json(record)
    atomic_write_json(record, old | {"rows": [r for r in old["rows"] if r["metric"] != "val_f1"]})
    pd.testing.assert_frame_equal(sweep_again_without_training(monkeypatch, root, tmp_path / "sw"), table)
    assert {r["metric"] for r in read_json(record)["rows"]} >= {"val_f1"}


def test_runs_trained_in_two_processes_give_the_same_table(swept, tmp_path):
    root, table = swept
    again = sweep("synth", ["mutex"], {"lr": [1e-3, 1e-2]}, [0, 1], out=tmp_path / "sw",
                  profile="tiny", data_root=root, progress=False, jobs=2, **OPTIONS)
    keys = ["lr", "seed", "checkpoint", "metric"]
    assert again[keys].equals(table[keys])
    assert again["value"].tolist() == pytest.approx(table["value"].tolist(), abs=1e-4)
    with pytest.raises(TimidError, match="jobs must be at least 1"):
        sweep("synth", ["mutex"], {"lr": [1e-3]}, [0], out=tmp_path / "bad", profile="tiny",
              data_root=root, progress=False, jobs=0, **OPTIONS)


def test_a_grid_of_the_checkpoint_rule_keeps_it_apart_from_the_checkpoint_scored(swept, tmp_path):
    root, _ = swept
    table = sweep("synth", ["mutex"], {"select": ["auc", "last"]}, [0], out=tmp_path / "sw",
                  profile="tiny", data_root=root, progress=False, **(OPTIONS | {"epochs": 1}))
    assert set(zip(table["select"], table["checkpoint"])) == {
        ("auc", "best"), ("auc", "last"), ("last", "best"), ("last", "last")}
    assert len(summary(table, ["select"])) == 4


def test_grid_parsing_and_bad_grids(tmp_path, capsys):
    assert parse_grid(["lr=5e-5,1e-4", "epochs=3", "select=last"]) == {
        "lr": [5e-5, 1e-4], "epochs": [3], "select": ["last"]}
    with pytest.raises(TimidError, match="expected NAME=VALUE"):
        parse_grid(["lr"])
    code = main(["sweep", "--grid", "lr", "--out", str(tmp_path)])
    assert code == 2 and "expected NAME=VALUE" in capsys.readouterr().err
    assert sweep_module.grid_points({"a": [1, 2], "b": ["x"]}) == [{"a": 1, "b": "x"},
                                                                   {"a": 2, "b": "x"}]
