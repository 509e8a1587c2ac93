"""The cost model of `timid reproduce --plan` (timid.costs): the work it counts is what the
pipeline does, its times follow from the unit costs, and --plan runs nothing."""

from __future__ import annotations

import json

import numpy as np
import pytest

from timid import costs
from timid.cli import main
from timid.errors import TimidError
from timid.experiments import chapters
from timid.features.config import FeatureConfig
from timid.features.segments import SEGMENT_LENGTH
from timid.io import read_json
from timid.paths import REPO_ROOT
from timid.profiles import get_profile

UNITS = {"render": {"96": 1e-3, "160": 2e-3},
         "backbone": {"efficientnet_lite0": {"160": 4e-3}, "propositions": {"160": 3e-3}},
         "training": {model: {"segment_epoch_seconds": 1e-3, "video_epoch_seconds": 0.5,
                                  "cell_seconds": 2.0}
                      for model in ("timid", "timid_pseudo", "pel4vad", "lstm_ae")},
         "notebook_seconds": 10.0, "drawn_frame_seconds": 0.25, "measured_at": "then", "cores": 2}


def by_stage(profile: str, units=None) -> dict[str, costs.StageWork]:
    return {stage.stage: stage for stage in costs.stage_work(profile, units)}


def test_the_counted_work_is_that_of_the_committed_default_dataset():
    committed = read_json(REPO_ROOT / "data_manifests" / "default.json")
    episodes = committed["episodes"]
    profile = get_profile("default")
    work = by_stage("default")
    arm = profile.arm.episodes
    assert work["generation"].counts["episodes"] == len(episodes) + arm
    videos = sum(len(ep["views"]) for ep in episodes)
    assert work["extraction"].counts["videos"] == videos + arm * len(profile.arm.views)
    frame_views = sum(ep["n_frames"] * len(ep["views"]) for ep in episodes)
    counted = work["generation"].counts["frames rendered (a view)"]
    arm_frames = round(costs.ARM_SECONDS * profile.arm.fps) * arm * len(profile.arm.views)
    assert counted - arm_frames == pytest.approx(frame_views, rel=0.1)  # lengths drawn around the mean
    segments = sum(ep["n_frames"] // SEGMENT_LENGTH * len(ep["views"]) for ep in episodes)
    assert work["extraction"].counts["segments"] > 0.85 * segments


def test_every_cell_of_the_books_grids_is_counted_once_and_the_ladders_perfect_perception_too():
    cells = costs.grid_cells("default")
    perfect = chapters.perfect_perception("default")
    assert len(cells) == len(set(cells)) + len(perfect)
    assert 0 < len(perfect) < len(chapters.ladder("default"))  # the side seeds only
    assert set(chapters.comparison("default")[0]) <= set(cells)
    training = by_stage("default")["training"]
    assert training.counts["cells"] == len(cells) == training.jobs
    restarts = get_profile("default").train.restarts
    assert training.counts["trainings"] > training.counts["cells"]  # TIMID's restarts
    assert training.counts["trainings"] <= restarts * training.counts["cells"]


def test_times_follow_from_the_unit_costs():
    work = by_stage("default", UNITS)
    frames = work["generation"].counts["frames rendered (a view)"]
    arm_frames = round(costs.ARM_SECONDS * 8) * 60 * 3
    # the multi-robot videos at 160 px, the arm's at its 160 px too: 2e-3 a frame-view
    assert work["generation"].cpu_seconds == pytest.approx(2e-3 * frames)
    assert work["generation"].parts["default-arm"] == pytest.approx(2e-3 * arm_frames)
    assert work["extraction"].cpu_seconds == pytest.approx(  # the default's propositions
        3e-3 * work["extraction"].counts["backbone frames"])
    training = work["training"]
    assert training.cpu_seconds == pytest.approx(
        2.0 * training.counts["trainings"] + 0.5 * training.counts["video-epochs"]
        + 1e-3 * training.counts["segment-epochs"])
    # notebooks 03 (once a task), 04-09 and the results page start one after another, and
    # chapter 07 draws a player of one 22 s video at 10 fps a task: 110 frames and a 40-frame GIF
    assert training.counts["notebooks"] == 9 and training.counts["frames drawn"] == 2 * (110 + 40)
    serial = 9 * 10.0 + 300 * 0.25
    assert training.serial_seconds == pytest.approx(serial)
    assert work["generation"].serial_seconds == work["extraction"].serial_seconds == 10.0
    assert "frames drawn" not in work["generation"].counts
    assert training.wall_seconds(2) == pytest.approx(training.cpu_seconds / 2 + serial)
    assert training.wall_seconds(10 ** 6) == pytest.approx(training.cpu_seconds / training.jobs + serial)
    assert training.wall_seconds(2, {"2": 1.5}) == pytest.approx(training.cpu_seconds / 1.5 + serial)
    assert training.wall_seconds(16, {"2": 1.5}) == pytest.approx(training.cpu_seconds / 16 + serial)
    assert by_stage("default")["training"].serial_seconds == 0.0  # without unit costs


def test_costs_are_linear_in_the_pixels_through_the_measured_sizes():
    assert costs.render_cost(UNITS, 96) == pytest.approx(1e-3)
    assert costs.render_cost(UNITS, 160) == pytest.approx(2e-3)
    between = 1e-3 + 1e-3 * (128 ** 2 - 96 ** 2) / (160 ** 2 - 96 ** 2)
    assert costs.render_cost(UNITS, 128) == pytest.approx(between)
    whole = FeatureConfig(backbone="efficientnet_lite0", input_size=320)
    assert costs.backbone_cost(UNITS, whole) == pytest.approx(16e-3)  # one size: by the pixels
    three = {"96": 1.0, "160": 2.0, "224": 3.5}  # least squares through three
    line = np.polyfit(np.array([96, 160, 224]) ** 2, [1.0, 2.0, 3.5], 1)
    assert costs.by_pixels(three, 192) == pytest.approx(np.polyval(line, 192 ** 2))


def test_a_model_or_a_backbone_without_a_cost_is_named():
    units = json.loads(json.dumps(UNITS))
    del units["training"]["pel4vad"]
    with pytest.raises(TimidError, match="'pel4vad'"):
        costs.stage_work("tiny", units)
    del units["backbone"]["propositions"]
    with pytest.raises(TimidError, match="backbone 'propositions'"):
        costs.stage_work("default", units)


def test_the_plan_table_sums_the_stages():
    table = costs.plan_table(costs.stage_work("tiny", UNITS), cores=(2, 16))
    assert list(table["stage"]) == [*costs.STAGES, "all"]
    body, total = table.iloc[:-1], table.iloc[-1]
    assert total["CPU min (one core)"] == pytest.approx(body["CPU min (one core)"].sum())
    assert (body["wall min, 16 cores"] <= body["wall min, 2 cores"]).all()


def test_plan_prints_the_work_and_runs_nothing(tmp_path, monkeypatch, capsys):
    results = tmp_path / "benchmarks.json"
    video = {key: UNITS[key] for key in ("render", "backbone", "cores")} | {"measured_at": "2026-01-02"}
    training = {"training": UNITS["training"], "measured_at": "2026-01-01"}
    notebook = {"notebook_seconds": 10.0, "drawn_frame_seconds": 0.25, "measured_at": "2026-01-03"}
    sections = {costs.VIDEO_SECTION: video, costs.TRAINING_SECTION: training}
    assert costs.unit_costs_of({"sections": sections}) is None  # a section missing
    results.write_text(json.dumps({"sections": sections | {costs.NOTEBOOK_SECTION: notebook}}))
    monkeypatch.setenv("TIMID_BENCHMARKS", str(results))
    assert costs.load_unit_costs() == costs.unit_costs_of(read_json(results))
    assert costs.load_unit_costs()["training"] == UNITS["training"]
    data = tmp_path / "data"
    assert main(["reproduce", "--profile", "paper", "--plan", "--data-root", str(data)]) == 0
    out = capsys.readouterr().out
    assert "1,323 episodes" in out and "wall min, 64 cores" in out and "measured 2026-01-03" in out
    assert not data.exists()
    monkeypatch.setenv("TIMID_BENCHMARKS", str(tmp_path / "none.json"))
    monkeypatch.setattr(costs, "UNIT_COSTS", tmp_path / "none_either.json")
    assert costs.load_unit_costs() is None
    assert "times not estimated" in "\n".join(costs.plan_lines("tiny"))


def test_measured_stage_times_are_read_from_the_executed_notebooks_and_set_against_the_model(tmp_path):
    from timid.book import EXECUTED_DIR

    folder = tmp_path / "run" / EXECUTED_DIR
    folder.mkdir(parents=True)
    for name, seconds in (("01_dataset", 60.0), ("02_features", 30.0), ("03_train_mutex", 100.0),
                          ("03_train_ordering", 20.0), ("results", 5.0), ("intro", 999.0)):
        (folder / f"{name}.ipynb").write_text(json.dumps(
            {"cells": [], "metadata": {"timid": {"seconds": seconds}}}))
    assert costs.measured_stages(tmp_path / "run") == {
        "generation": 60.0, "extraction": 30.0, "training": 125.0}  # the site's pages not counted
    table = costs.record_measured("tiny", tmp_path / "run", "here", table=tmp_path / "measured.csv")
    again = costs.record_measured("tiny", tmp_path / "run", "again", table=tmp_path / "measured.csv")
    assert len(table) == len(again) == 3 and set(again["note"]) == {"again"}  # replaced, not added
    compared = costs.comparison_table(again, UNITS).set_index("stage")
    predicted = by_stage("tiny", UNITS)["generation"].wall_seconds(int(again["cores"][0])) / 60
    assert compared.loc["generation", "predicted min"] == pytest.approx(predicted)
    assert compared.loc["generation", "measured / predicted"] == pytest.approx(1.0 / predicted)
    page = costs.render_page(UNITS, again)
    assert "## Predicted against measured" in page and "| paper | training |" in page


def test_the_page_sets_the_paper_slice_against_the_line_that_prices_other_sizes():
    units = json.loads(json.dumps(UNITS)) | {"paper_slice_frames": 6000}
    assert "paper's slice" not in costs.render_page(units, costs.pd.DataFrame())  # no 224 px
    units["render"]["224"] = 4e-3  # on the line through 96 and 160 px: 2.5e-3
    line = costs.by_pixels(units["render"], 224)
    page = costs.render_page(units, costs.pd.DataFrame())
    assert "## The paper's slice" in page and "6,000 frames of a view at 224 px" in page
    assert f"gives {line * 6000 / 60:.1f} min ({line / 4e-3:.2f} of it)" in page


def test_a_recipe_with_patience_is_priced_at_the_epochs_it_trains_about():
    from timid.models.timid.config import TIMIDSettings

    assert costs.trained_epochs(None) == 0  # zero-shot: no training
    assert costs.trained_epochs(TIMIDSettings(epochs=50)) == 50
    assert costs.trained_epochs(TIMIDSettings(epochs=50, patience=25)) == pytest.approx(
        costs.KEPT_EPOCH + 26)
    assert costs.trained_epochs(TIMIDSettings(epochs=30, patience=25)) == 30  # at most all
