"""Experiments: grid runs with resume, tidy tables, seed statistics and the win rule."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from test_data import BACKBONE, ENCODER, make_feature_tree

from timid.errors import TimidError
from timid.experiments import grid as grid_module
from timid.experiments.grid import Cell, grid, records_table, run_grid, run_records
from timid.experiments.stats import aggregate, mean_std, pivot, verdict

OPTIONS = {"backbone": BACKBONE, "prompt_encoder": ENCODER, "epochs": 2}


def test_grid_is_the_full_product_in_order():
    cells = grid(["d"], [("timid", "full"), ("timid", "temporal_only")], ["mutex", "ordering"], [0, 1])
    assert len(cells) == 8 and len(set(cells)) == 8
    assert cells[0] == Cell("d", "timid", "full", "mutex", 0)
    assert cells[-1] == Cell("d", "timid", "temporal_only", "ordering", 1)
    assert cells[0].run_dir("/r").as_posix() == "/r/d/mutex/timid/full/seed0"


@pytest.fixture(scope="module")
def ran(tmp_path_factory):
    root = tmp_path_factory.mktemp("grid")
    make_feature_tree(root, dim=16, text_dim=8)
    cells = grid(["synth"], [("timid", "full")], ["mutex"], [0, 1])
    return root, cells, run_grid(cells, root / "runs", "tiny", root, OPTIONS, progress=False)


def test_run_grid_returns_a_tidy_table_of_every_cell_domain_and_metric(ran):
    root, cells, table = ran
    assert list(table.columns) == ["dataset", "model", "variant", "task", "seed", "domain",
                                   "metric", "value"]
    assert sorted(table["seed"].unique()) == [0, 1]
    assert set(table["domain"]) == {"sim", "shifted", "train"}
    f1 = table[(table.metric == "F1") & (table.domain == "sim")].sort_values("seed")["value"]
    saved = [json.loads((c.run_dir(root / "runs") / "cell.json").read_text()) for c in cells]
    assert f1.tolist() == pytest.approx([s["test"]["sim"]["F1"] for s in saved])
    assert (table[table.metric == "train_seconds"]["value"] > 0).all()


def test_a_finished_cell_is_read_back_not_rerun(ran, monkeypatch):
    root, cells, table = ran

    def must_not_train(*args, **kwargs):
        raise AssertionError("a finished cell was trained again")

    monkeypatch.setattr(grid_module, "train_cell", must_not_train)
    again = run_grid(cells, root / "runs", "tiny", root, OPTIONS, progress=False)
    pd.testing.assert_frame_equal(again, table)
    run_dir = cells[0].run_dir(root / "runs")
    stored = json.loads((run_dir / "cell.json").read_text())["checkpoint"]
    assert not Path(stored).is_absolute()  # the cell folder can move; no machine path in it
    record = run_records(cells[:1], root / "runs", "tiny", root, OPTIONS, progress=False)[0]
    assert Path(record["checkpoint"]) == run_dir / stored and Path(record["checkpoint"]).is_file()
    with pytest.raises(TimidError, match=r"cell\.json: made with other settings"):
        run_grid(cells, root / "runs", "tiny", root, OPTIONS | {"epochs": 3}, progress=False)


def test_a_record_made_before_a_change_of_the_profile_is_refused_and_the_field_named(ran, monkeypatch):
    """The profile's own settings, not only the options, are what a finished cell must match."""
    import dataclasses

    import timid.profiles as profiles

    root, cells, _ = ran
    tiny = profiles.PROFILES["tiny"]
    changed = dataclasses.replace(tiny, train=dataclasses.replace(tiny.train, dropout=0.7))
    monkeypatch.setitem(profiles.PROFILES, "tiny", changed)
    with pytest.raises(TimidError, match=r"settings\.dropout: recorded 0\.2, now 0\.7"):
        run_grid(cells[:1], root / "runs", "tiny", root, OPTIONS, progress=False)


def test_a_cell_trained_before_by_timid_train_keeps_that_training_time(ran, tmp_path):
    from timid.engine import train

    root, cells, _ = ran
    cell = cells[0]
    trained = train(cell.as_run("tiny", OPTIONS), out=cell.run_dir(tmp_path), data_root=root,
                    progress=False)
    assert trained.train_seconds > 0
    record = run_records([cell], tmp_path, "tiny", root, OPTIONS, progress=False)[0]
    assert record["train_seconds"] == trained.train_seconds  # the fit's, not the read-back's
    assert record["test"] == trained.metrics


def _test_metrics(record: dict) -> dict:
    return {domain: {k: v for k, v in found.items() if k != "inference_seconds"}
            for domain, found in record["test"].items()}


def test_cells_trained_in_parallel_equal_cells_trained_one_after_another(ran, tmp_path, monkeypatch):
    from timid.devices import torch_threads

    root, cells, _ = ran
    cells = cells + grid(["synth"], [("timid", "temporal_only")], ["mutex"], [0])
    monkeypatch.setattr(grid_module.os, "cpu_count", lambda: 2)  # one thread per process
    with torch_threads(1):
        one = run_records(cells, tmp_path / "one", "tiny", root, OPTIONS, progress=False, jobs=1)
    two = run_records(cells, tmp_path / "two", "tiny", root, OPTIONS, progress=False, jobs=2)
    assert [r["cell"] for r in two] == [r["cell"] for r in one] == [c.__dict__ for c in cells]
    assert [_test_metrics(r) for r in two] == [_test_metrics(r) for r in one]


def test_a_failing_cell_in_parallel_is_raised(ran, tmp_path):
    root, cells, _ = ran
    with pytest.raises(TimidError, match="model 'nope'"):
        run_records([cells[0], Cell("synth", "nope", "default", "mutex", 0)], tmp_path, "tiny",
                    root, OPTIONS, progress=False, jobs=2)


def test_unknown_model_is_a_clear_error(tmp_path):
    with pytest.raises(TimidError, match="model 'nope'"):
        run_grid([Cell("synth", "nope", "default", "mutex", 0)], tmp_path, "tiny", tmp_path,
                 progress=False)


def tidy(values: dict[tuple[str, int], float]) -> pd.DataFrame:
    records = [{"cell": {"dataset": "d", "model": m, "variant": "v", "task": "mutex", "seed": s},
                "test": {"sim": {"F1": f}}, "train_seconds": 1.0} for (m, s), f in values.items()]
    return records_table(records)


def test_aggregate_is_mean_sample_std_and_count_over_seeds():
    values = {("a", 0): 0.5, ("a", 1): 0.7, ("a", 2): 0.9, ("b", 0): 0.4}
    summary = aggregate(tidy(values))
    a = summary[(summary.model == "a") & (summary.metric == "F1")].iloc[0]
    assert a["mean"] == pytest.approx(0.7) and a["n"] == 3
    assert a["std"] == pytest.approx(np.std([0.5, 0.7, 0.9], ddof=1))
    b = summary[(summary.model == "b") & (summary.metric == "F1")].iloc[0]
    assert b["n"] == 1 and np.isnan(b["std"])


@pytest.mark.parametrize("a, b, expected", [
    ((0.70, 0.02, 3), (0.60, 0.03, 3), "win"),          # 0.10 > 0.05
    ((0.60, 0.03, 3), (0.70, 0.02, 3), "loss"),
    ((0.70, 0.05, 3), (0.62, 0.04, 3), "within noise"),  # 0.08 <= 0.09
    ((0.90, 0.00, 1), (0.10, 0.01, 3), "one seed"),
])
def test_a_win_needs_a_difference_beyond_both_spreads(a, b, expected):
    row = lambda m, s, n: {"mean": m, "std": s, "n": n}  # noqa: E731
    assert verdict(row(*a), row(*b)) == expected


def test_lower_is_better_flips_the_verdict():
    assert verdict({"mean": 0.1, "std": 0.0, "n": 3}, {"mean": 0.5, "std": 0.1, "n": 3},
                   higher_is_better=False) == "win"


def test_display_table_shows_mean_std_in_percent_and_the_seed_count():
    summary = aggregate(tidy({("a", 0): 0.5, ("a", 1): 0.7, ("b", 0): 0.4}))
    table = pivot(summary, ["model"], {"F1": "F1 (%)"})
    assert table.loc["a", "F1 (%)"] == f"60.0 ± {100 * np.std([0.5, 0.7], ddof=1):.1f}"
    assert table.loc["b", "F1 (%)"] == "40.0" and table.loc["b", "seeds"] == 1
    assert mean_std(float("nan"), 0.0, 3) == "n/a"


def test_findings_say_in_words_whom_the_reference_beats_and_whom_it_cannot_be_told_from():
    from timid.experiments.report import findings, versus

    values = {("a", 0): 0.60, ("a", 1): 0.62, ("b", 0): 0.30, ("b", 1): 0.32,
              ("c", 0): 0.55, ("c", 1): 0.70, ("d", 0): 0.90, ("d", 1): 0.91}
    text = findings(versus(aggregate(tidy(values)), ("a", "v")), "F1")
    assert text.startswith("On mutex, a/v's F1 is 61.0 ± 1.4: better than b/v (31.0 ± 1.4); "
                           "worse than d/v (90.5 ± 0.7); not told apart over the seeds from c/v "
                           "(62.5 ± 10.6).")
    assert text.endswith("2 of 3 comparisons are decided beyond the seeds' spread (1 better, "
                         "1 worse).")
    one = findings(versus(aggregate(tidy({("a", 0): 0.6, ("b", 0): 0.3})), ("a", "v")), "F1")
    assert "on one seed beside b/v (30.0)" in one and one.endswith("none of these comparisons is decided.")
    assert findings(versus(aggregate(tidy({("b", 0): 0.3})), ("a", "v")), "F1").startswith("Nothing")


def test_run_findings_read_the_gap_between_telling_videos_apart_and_finding_the_mistake():
    from timid.experiments.report import run_findings

    metrics = {"sim": {"F1": 0.25, "roc_auc": 0.70, "video_roc_auc": 0.95},
               "shifted": {"F1": 0.10, "roc_auc": 0.60, "video_roc_auc": 0.80}}
    text = run_findings("mutex", metrics)
    assert text.startswith("Trained on mutex with one label a video, TIMID reaches on the sim test "
                           "set F1 25.0 %, frame ROC-AUC 70.0 % and video ROC-AUC 95.0 %; on the "
                           "shifted test set F1 10.0 %")
    assert "(25 points between the two ROC-AUCs)" in text
    close = run_findings("mutex", {"sim": {"F1": 0.5, "roc_auc": 0.9, "video_roc_auc": 0.93}})
    assert close.endswith("within 3 points: where it tells the videos apart, it also finds the "
                          "mistake inside them.")


def test_one_layout_names_a_runs_folder_for_the_engine_and_the_grid(monkeypatch, tmp_path):
    from pathlib import Path

    from timid import paths
    from timid.engine import Run

    expected = Path("r") / "release_mutex" / "mutex" / "timid" / "full" / "seed2"
    assert paths.run_dir("r", "release:mutex", "mutex", "timid", "full", 2) == expected
    assert Cell("release:mutex", "timid", "full", "mutex", 2).run_dir("r") == expected
    monkeypatch.setenv("TIMID_RUNS", str(tmp_path))
    assert Run("release:mutex", "mutex", seed=2).folder() == tmp_path / expected.relative_to("r")
