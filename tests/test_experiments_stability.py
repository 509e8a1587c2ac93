"""Where TIMID's segment scores go: the localisation shares and the modes they make."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from timid.experiments import stability
from timid.metrics import VideoScores

SEGMENT = 16


def video(key, truth, probabilities) -> VideoScores:
    """A scored video of ``len(truth)`` segments whose frame labels repeat ``truth``."""
    frames = np.repeat(np.asarray(truth, dtype=np.int64), SEGMENT)
    return VideoScores(key, int(max(truth)), np.asarray(probabilities, dtype=float), frames)


def test_hit_and_spill_read_only_the_mistake_videos():
    videos = [video("a", [0, 1, 1, 0], [0.1, 0.9, 0.4, 0.6]),
              video("b", [1, 0, 0, 0], [0.5, 0.0, 0.0, 0.49]),
              video("normal", [0, 0, 0, 0], [1.0, 1.0, 1.0, 1.0])]
    # mistake segments: 0.9, 0.4, 0.5 -> 2 of 3 flagged; the others: 0.1, 0.6, 0.0, 0.0, 0.49
    assert stability.localisation(videos) == pytest.approx({"hit": 2 / 3, "spill": 1 / 5})


def test_localisation_needs_a_mistake_video():
    with pytest.raises(ValueError, match="no mistake video"):
        stability.localisation([video("normal", [0, 0], [0.2, 0.9])])


class Local:
    """Scores each segment by its own feature: the evidence is where it flags."""

    def score_video(self, video):
        return video.features[:, 0].astype(float)


class After:
    """Flags a quiet segment after an active one: its flags are not the evidence."""

    def score_video(self, video):
        active = video.features[:, 0] > 0
        return (~active & (np.cumsum(active) > 0)).astype(float)


def loaded(label, values):
    from timid.data import LoadedVideo

    return LoadedVideo(f"v{values}", label, np.asarray(values, dtype=np.float32)[:, None])


@pytest.mark.parametrize("module, expected", [(Local(), 1.0), (After(), 0.0)])
def test_sufficiency_replays_the_flagged_segments_of_each_mistake_video(module, expected):
    videos = [loaded(1, [0, 1, 1, 0]), loaded(1, [1, 0, 0]), loaded(0, [0, 1, 0])]
    probabilities = [module.score_video(v) for v in videos]
    assert stability.evidence_sufficiency(module, videos, probabilities) == expected


def test_a_mistake_video_with_nothing_flagged_is_not_sufficient():
    videos = [loaded(1, [0, 0]), loaded(1, [0, 1])]
    probabilities = [Local().score_video(v) for v in videos]
    assert stability.evidence_sufficiency(Local(), videos, probabilities) == 0.5
    with pytest.raises(ValueError, match="no mistake video"):
        stability.evidence_sufficiency(Local(), videos[:0], [])


@pytest.mark.parametrize("hit, spill, mode", [
    (1.0, 0.0, "localised"), (0.5, 0.2, "localised"), (0.9, 0.21, "smeared"),
    (1.0, 1.0, "smeared"), (0.49, 0.0, "misplaced"), (0.0, 0.9, "misplaced")])
def test_failure_modes(hit, spill, mode):
    assert stability.failure_mode(hit, spill) == mode


def test_the_summary_gives_each_configuration_its_spread_and_modes():
    table = pd.DataFrame({"loss": ["paper"] * 3 + ["sparsity"] * 2,
                          "task": ["mutex"] * 5,
                          "test_f1": [0.2, 0.4, 0.6, 0.7, 0.7],
                          "mode": ["smeared", "smeared", "localised", "localised", "localised"]})
    summary = stability.summary(table).set_index("loss")
    assert summary.loc["paper", "test_f1_mean"] == pytest.approx(0.4)
    assert summary.loc["paper", "test_f1_std"] == pytest.approx(0.2)
    assert (summary.loc["paper", "smeared"], summary.loc["paper", "localised"]) == (2, 1)
    assert (summary.loc["sparsity", "smeared"], summary.loc["sparsity", "seeds"]) == (0, 2)
    # with a backbone column, the same loss on two backbones is two configurations
    both = pd.concat([table.assign(backbone="trace"), table.assign(backbone="cnn", test_f1=0.1)])
    split = stability.summary(both).set_index(["backbone", "loss"])
    assert split.loc[("trace", "paper"), "test_f1_mean"] == pytest.approx(0.4)
    assert split.loc[("cnn", "paper"), "test_f1_mean"] == pytest.approx(0.1)


def test_best_of_picks_by_validation_sufficiency_in_every_set_of_seeds():
    table = pd.DataFrame({"loss": ["paper"] * 3, "task": ["mutex"] * 3, "seed": [0, 1, 2],
                          "val_sufficiency": [0.0, 1.0, 1.0], "val_video_auc": [1.0, 0.9, 1.0],
                          "test_f1": [0.1, 0.5, 0.7]})
    one = stability.best_of(table, 1).iloc[0]
    assert one["sets"] == 3 and one["test_f1_mean"] == pytest.approx((0.1 + 0.5 + 0.7) / 3)
    # pairs {0,1} -> 1, {0,2} -> 2, {1,2} -> 2 (equal sufficiency, higher video AUC)
    two = stability.best_of(table, 2).iloc[0]
    assert two["sets"] == 3 and two["test_f1_mean"] == pytest.approx((0.5 + 0.7 + 0.7) / 3)


def test_the_losses_compared_are_the_papers_and_two_single_changes():
    from timid.models.timid.config import Recipe

    paper = stability.LOSSES["paper"]
    assert paper == stability.STUDIED
    assert (paper["contrastive_weight"], paper["sparsity_weight"], paper["restarts"]) == (1.0, 0.0, 1)
    for overrides in stability.LOSSES.values():
        Recipe(**overrides)  # each names recipe fields
        assert len({k for k in overrides if overrides[k] != paper[k]}) <= 1
    assert stability.RECIPE == {"profile": {}}  # --recipe: the profile's own, untouched


def test_the_table_trains_every_loss_on_perfect_perception_and_real_features(tiny_site, tmp_path):
    """On the tiny site's data (its chapter 09 extracted the trace features): one row a
    backbone, loss, task and seed, each with its validation and test reading, read on the
    features it was trained on; a second call reads them back."""
    data = tiny_site / "data"
    table = stability.stability_table("tiny", 1, tmp_path / "runs", data, jobs=1)
    assert stability.backbones("tiny") == ("trace", "efficientnet_lite0")
    assert len(table) == 2 * len(stability.LOSSES) * 2
    assert set(table["backbone"]) == {"trace", "efficientnet_lite0"}
    assert set(table["loss"]) == set(stability.LOSSES) and set(table["task"]) == {"mutex", "ordering"}
    # the two backbones' runs are apart: each its own training, so their readings differ
    by_backbone = table.set_index(["loss", "task", "backbone"])["val_f1"].unstack()
    assert not by_backbone["trace"].equals(by_backbone["efficientnet_lite0"])
    for column in ("val_video_auc", "val_sufficiency", "val_f1", "test_f1", "hit", "spill"):
        assert table[column].between(0, 1).all(), column
    assert set(table["mode"]) <= {"localised", "smeared", "misplaced"}
    again = stability.stability_table("tiny", 1, tmp_path / "runs", data, jobs=1)
    pd.testing.assert_frame_equal(table, again)


def test_the_findings_give_each_backbone_its_auc_range_modes_and_the_gain_of_choosing():
    runs = pd.DataFrame({"backbone": ["trace"] * 3 + ["cnn"] * 3, "loss": ["paper"] * 6,
                         "task": ["mutex"] * 6, "seed": [0, 1, 2] * 2,
                         "val_sufficiency": [0.0, 1.0, 0.5, 0.2, 0.1, 0.0],
                         "val_video_auc": [1.0, 0.95, 0.9, 0.5, 0.8, 0.44],
                         "test_f1": [0.1, 0.8, 0.3, 0.2, 0.1, 0.3],
                         "mode": ["misplaced", "localised", "smeared"] + ["misplaced"] * 3})
    text = stability.findings(runs, restarts=2)
    assert "On `trace` the kept checkpoints' validation video ROC-AUC runs from 90 to 100 %" in text
    assert "of its 3 runs 1 localised, 1 smeared, 1 misplaced" in text
    # trace: pairs {0,1} -> 1, {0,2} -> 2, {1,2} -> 1: (0.8 + 0.3 + 0.8) / 3
    assert "the most sufficient of 2: paper 40.0 -> 63.3." in text
    assert "On `cnn` the kept checkpoints' validation video ROC-AUC runs from 44 to 80 %" in text
    assert "of its 3 runs 0 localised, 0 smeared, 3 misplaced" in text
