"""The chapters' grids: every registered model, TIMID's ablations, the shuffled control."""

from __future__ import annotations

import numpy as np
import pytest

from timid.experiments import chapters
from timid.experiments.examples import pick_examples
from timid.metrics import VideoScores
from timid.profiles import ExperimentConfig, get_profile


def test_comparison_covers_every_registered_model_on_every_task_and_seed():
    cells, not_measured = chapters.comparison("default")
    seeds = get_profile("default").experiments.seeds
    measured = {(c.model, c.variant) for c in cells}
    assert ("timid", "full") in measured and seeds >= 3
    for model in chapters.registered():
        assert model in {m for m, _ in measured} | set(not_measured["model"])
    assert len(cells) == len(measured) * len(get_profile("default").dataset.tasks) * seeds
    assert {c.dataset for c in cells} == {"default"}


def test_tiny_runs_one_seed_the_claimed_ablations_on_every_task_and_the_others_on_its_ablation_tasks():
    assert {c.seed for c in chapters.comparison("tiny")[0]} == {0}
    ablation = chapters.ablation("tiny")
    tiny = get_profile("tiny")
    side = set(tiny.experiments.ablation_tasks)
    assert side < set(tiny.dataset.tasks)
    for variant in chapters.ABLATIONS:
        tasks = {c.task for c in ablation if c.variant == variant}
        assert tasks == (set(tiny.dataset.tasks) if variant in chapters.CLAIMED_ABLATIONS else side)
    assert [c.variant for c in ablation if c.seed == 0][0] == "full"
    assert {"no_prior", "no_causal"} <= {c.variant for c in ablation}


def test_the_claims_rows_take_every_seed_and_the_side_rows_the_first_side_seeds():
    every, side = chapters.seeds("default"), chapters.side_seeds("default")
    assert side == every[:len(side)] and len(side) < len(every)
    by_variant = {}
    for cell in chapters.ablation("default"):
        by_variant.setdefault(cell.variant, set()).add(cell.seed)
    assert {v for v, s in by_variant.items() if s == set(every)} == set(chapters.CLAIMED_ABLATIONS)
    assert all(by_variant[v] == set(side) for v in chapters.ABLATIONS
               if v not in chapters.CLAIMED_ABLATIONS)
    for side_rows in (chapters.releases, chapters.shuffled, chapters.perfect_perception):
        assert {c.seed for c in side_rows("default")} == set(side)
    assert {c.seed for c in chapters.comparison("default")[0]} == set(every)
    assert chapters.side_seeds("tiny") == chapters.seeds("tiny")  # unset: the claims' seeds


@pytest.mark.parametrize("seeds, side", [(3, 4), (3, 0), (0, None)])
def test_side_seeds_beyond_the_claims_seeds_are_an_error(seeds, side):
    with pytest.raises(ValueError, match="side_seeds"):
        ExperimentConfig(seeds=seeds, side_seeds=side)


def test_an_ablation_the_registry_lacks_is_an_error(monkeypatch):
    monkeypatch.setattr(chapters, "ABLATIONS", ("full", "no_such_switch"))
    with pytest.raises(ValueError, match="no_such_switch"):
        chapters.ablation("tiny")
    assert {c.dataset for c in chapters.shuffled("tiny")} == {"tiny-shuffled"}


def test_release_cells_only_where_the_release_is_on_disk(tmp_path):
    assert chapters.release("tiny", tmp_path) == []
    (tmp_path / "release" / "mutex").mkdir(parents=True)
    cells = chapters.release("tiny", tmp_path)
    assert cells and {c.dataset for c in cells} == {"release:mutex"}


def scored(key, label, probabilities, truth):
    return VideoScores(key, label, np.array(probabilities, dtype=float),
                       np.repeat(np.array(truth, dtype=np.uint8), 16))


def test_examples_are_picked_by_rule():
    videos = [scored("a", 1, [0.9, 0.8], [1, 0]), scored("b", 1, [0.1, 0.2], [1, 1]),
              scored("c", 0, [0.4, 0.3], [0, 0]), scored("d", 0, [0.95, 0.1], [0, 0])]
    picked = pick_examples(videos)
    assert picked["mistake"].key == "b"   # most mistake frames
    assert picked["normal"].key == "c"    # lowest top score among normal videos
    assert picked["failure"].key == "d"   # |0 - 0.95| is the largest error


def test_localisation_compares_scores_on_and_off_the_mistake_frames_of_mistake_videos():
    from timid.experiments.examples import localisation

    videos = [scored("a", 1, [0.9, 0.1], [1, 0]), scored("b", 1, [0.5, 0.3], [0, 1]),
              scored("c", 0, [1.0, 1.0], [0, 0])]  # normal videos do not count
    found = localisation(videos)
    assert found["on mistake frames"] == pytest.approx((0.9 + 0.3) / 2)
    assert found["on other frames"] == pytest.approx((0.1 + 0.5) / 2)
    assert found["contrast"] == pytest.approx(0.3)


def test_arm_block_runs_the_table_i_models_on_the_profiles_arm_dataset_and_lists_the_rest():
    cells, not_measured = chapters.arm("default")
    assert {c.dataset for c in cells} == {"default-arm"} and {c.task for c in cells} == {"grasp"}
    pairs = {(c.model, c.variant) for c in cells} | set(zip(not_measured["model"], not_measured["variant"]))
    assert pairs == {("timid", "full"), ("lstm_ae", "default"), ("pel4vad", "default"),
                     ("qwen2_5_vl", "zero_shot"), ("qwen2_5_vl", "finetuned")}
    assert not {("timid", "full"), ("lstm_ae", "default")} & set(zip(not_measured["model"], not_measured["variant"]))
    seeds = get_profile("default").experiments.seeds
    assert {c.seed for c in cells} == set(range(seeds))
    assert len(cells) == seeds * len({(c.model, c.variant) for c in cells})
    assert {c.seed for c in chapters.arm("tiny")[0]} == {0}


def test_measurable_splits_pairs_by_the_models_own_reason(monkeypatch):
    monkeypatch.setattr(chapters, "unavailable", lambda model, profile: "no weights" if model == "b" else None)
    kept, missing = chapters.measurable([("a", "x"), ("b", "y"), ("a", "z")], "tiny")
    assert kept == [("a", "x"), ("a", "z")]
    assert missing.to_dict("records") == [{"model": "b", "variant": "y", "reason": "no weights"}]
