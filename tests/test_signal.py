"""The signal ladder: the trace backbone (perfect perception) and the probes of the rungs."""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest
from test_features_support import make_dataset

from timid import paths
from timid.errors import TimidError
from timid.experiments import signal
from timid.features.cache import extract_dataset, read_features
from timid.features.config import FeatureConfig
from timid.features.trace import DIM, NOISE, PROPOSITIONS, TraceBackbone, proposition_shares
from timid.io import atomic_write_json
from timid.manifest import load_manifest, save_manifest

TRACE = FeatureConfig(backbone="trace", input_size=64, frames_per_segment=2)


def write_traces(root, manifest, pattern) -> None:
    """Trace files whose frame ``i`` of episode ``k`` holds ``pattern(k, i)``."""
    for k, episode in enumerate(manifest.episodes):
        frames = [sorted(pattern(k, i)) for i in range(episode.n_frames)]
        atomic_write_json(paths.trace_path(manifest.name, episode.id, root),
                          {"episode": episode.id, "propositions": frames})


def lion_then_ball(k, i):
    """Episode k: the lion in frames [0, 16), the ball from 8 on, two robots at the ball in
    odd episodes' last 16 frames."""
    held = ({"lion"} if i < 16 else set()) | ({"ball"} if i >= 8 else set())
    return held | ({"ball2"} if k % 2 and i >= 24 else set())


def test_shares_per_segment_by_hand():
    frames = [["lion"], ["ball", "lion"], [], ["ball"], ["ball", "ball2"], ["lion"]]
    shares = proposition_shares(frames, length=2)
    # segments [0, 2), [2, 4), [4, 6); columns lion, ball, lion&ball, lion2, ball2
    assert PROPOSITIONS == ("lion", "ball", "lion&ball", "lion2", "ball2")
    np.testing.assert_array_equal(shares, [[1, .5, .5, 0, 0], [0, .5, 0, 0, 0], [.5, .5, 0, 0, .5]])
    # a last partial segment of at least half a window is kept, a shorter one dropped
    assert proposition_shares(frames[:5], length=2).shape == (3, 5)
    assert proposition_shares(frames[:5], length=4).shape == (1, 5)


def test_trace_backbone_embeds_the_shares_of_each_video(tmp_path):
    manifest = make_dataset(tmp_path, episodes=2, n_frames=40)
    write_traces(tmp_path, manifest, lion_then_ball)
    summary = extract_dataset("unit", TRACE, root=tmp_path, progress=False)
    assert len(summary["extracted"]) == 4 and not summary["failed"]
    weights = TraceBackbone(input_size=64, frames_per_segment=2).model.weight.detach().numpy()
    for k, episode in enumerate(manifest.episodes):
        truth = proposition_shares([sorted(lion_then_ball(k, i)) for i in range(40)])
        views = [read_features(paths.feature_path("unit", "trace", episode.id, view, tmp_path),
                               "trace") for view in episode.views]
        assert views[0].shape == (1, 3, DIM)
        assert not np.allclose(views[0], views[1])  # each view draws its own noise
        for features in views:
            recovered, *_ = np.linalg.lstsq(weights, features[0].T, rcond=None)
            np.testing.assert_allclose(recovered.T, truth, atol=0.15)
            residual = features[0] - truth @ weights.T
            assert 0.8 * NOISE < residual.std() < 1.2 * NOISE


def test_trace_features_are_the_same_on_a_rerun(tmp_path):
    for folder in ("a", "b"):
        manifest = make_dataset(tmp_path / folder, episodes=1, n_frames=40)
        write_traces(tmp_path / folder, manifest, lion_then_ball)
        extract_dataset("unit", TRACE, root=tmp_path / folder, progress=False)
    first, second = (np.load(paths.feature_path("unit", "trace", "ep000", "top", tmp_path / f))
                     for f in ("a", "b"))
    np.testing.assert_array_equal(first, second)


def test_a_trace_of_another_length_or_none_fails_that_video_only(tmp_path):
    manifest = make_dataset(tmp_path, episodes=2, n_frames=40)
    write_traces(tmp_path, manifest, lion_then_ball)
    short = dataclasses.replace(manifest.episodes[0], n_frames=48)
    save_manifest(dataclasses.replace(manifest, episodes=[short, manifest.episodes[1]]), tmp_path)
    paths.trace_path("unit", "ep001", tmp_path).unlink()
    summary = extract_dataset("unit", TRACE, root=tmp_path, progress=False)
    errors = " ".join(failure["error"] for failure in summary["failed"])
    assert len(summary["failed"]) == 4 and not summary["extracted"]
    assert "48" in errors and "ep001.json: no trace" in errors


def test_trace_backbone_refuses_a_video():
    backbone = TraceBackbone(input_size=64, frames_per_segment=2)
    with pytest.raises(TimidError, match="trace, not a video"):
        backbone.extract_video("robot.mp4")


def test_probed_propositions_of_the_two_tasks():
    assert signal.probed_propositions("mutex") == ("lion", "ball", "lion&ball")
    assert signal.probed_propositions("ordering") == ("lion", "ball", "lion&ball")


def _segments(features, truth):
    features = np.asarray(features, dtype=float).reshape(len(truth), -1)
    return signal.Segments(features, {"lion": np.asarray(truth, dtype=np.uint8)})


def test_probe_of_a_separable_target_is_perfect_and_of_noise_near_chance():
    rng = np.random.default_rng(0)
    truth = rng.integers(0, 2, 400)
    seen = _segments(truth + 0.1 * rng.normal(size=400), truth)
    scored = signal.probe(seen, seen, "lion")
    assert scored["ap"] == scored["roc_auc"] == 1.0
    assert scored["positives"] == pytest.approx(truth.mean())
    noise = signal.probe(_segments(rng.normal(size=(400, 3)), truth),
                         _segments(rng.normal(size=(400, 3)), rng.integers(0, 2, 400)), "lion")
    assert abs(noise["roc_auc"] - 0.5) < 0.1


def test_the_strong_probe_is_read_per_video_by_its_highest_segment():
    segments = signal.Segments(np.zeros((5, 1)), {signal.MISTAKE: np.zeros(5, np.uint8)},
                               videos=np.array([0, 0, 1, 1, 2]), video_labels=np.array([1, 0, 0]))
    # highest scores per video: 0.9, 0.3, 0.95 -> the mistake video ranks above one of two normal
    assert signal.video_read_out(segments, np.array([0.1, 0.9, 0.3, 0.2, 0.95])) == pytest.approx(0.5)
    assert np.isnan(signal.video_read_out(signal.Segments(np.zeros((2, 1)), {}), np.zeros(2)))


def test_probe_without_both_classes_is_not_a_number():
    one_class = _segments(np.arange(10), np.zeros(10))
    assert np.isnan(signal.probe(one_class, one_class, "lion")["ap"])


def test_probe_rungs_on_trace_features_read_every_view_and_the_truth(tmp_path):
    manifest = make_dataset(tmp_path, episodes=4, n_frames=40, views=("top",))
    episodes = [dataclasses.replace(ep, task="mutex", split="train" if k < 2 else "test")
                for k, ep in enumerate(manifest.episodes)]
    save_manifest(dataclasses.replace(manifest, episodes=episodes), tmp_path)
    write_traces(tmp_path, load_manifest("unit", tmp_path), lion_then_ball)
    extract_dataset("unit", TRACE, root=tmp_path, progress=False)
    segments = signal.split_segments("unit", "mutex", "test", "trace", tmp_path)
    assert segments.features.shape == (6, DIM)
    # segments [0,16) [16,32) [32,40): lion in the first; ball in the last two (and half
    # the first: ties count); both in the first; the mistake labels of make_dataset
    np.testing.assert_array_equal(segments.truth["lion"], [1, 0, 0] * 2)
    np.testing.assert_array_equal(segments.truth["ball"], [1, 1, 1] * 2)
    np.testing.assert_array_equal(segments.truth["lion&ball"], [1, 0, 0] * 2)
    np.testing.assert_array_equal(segments.truth["ball2"], [0, 0, 0, 0, 1, 1])
    np.testing.assert_array_equal(segments.truth[signal.MISTAKE], [0, 0, 0, 0, 1, 1])
    np.testing.assert_array_equal(segments.videos, [0, 0, 0, 1, 1, 1])
    np.testing.assert_array_equal(segments.video_labels, [ep.label for ep in episodes[2:]])
    table = signal.probe_rungs("unit", ["mutex"], "trace", tmp_path)
    assert list(table["target"]) == ["lion", "ball", "lion&ball", "lion&ball" + signal.CONJOINED,
                                     signal.MISTAKE]
    assert table["video_roc_auc"].iloc[:4].isna().all()
    assert list(table["rung"]) == ["perception"] * 4 + ["strong supervision"]
    with pytest.raises(TimidError, match="no sim val execution"):
        signal.split_segments("unit", "mutex", "val", "trace", tmp_path)


def test_a_conjunction_is_also_read_as_the_product_of_its_atoms_probes():
    # lion: x0 > 0, ball: x1 > 0, both: the quadrant, which one line cuts badly and two well
    rng = np.random.default_rng(0)

    def quadrant(n):
        x = rng.uniform(-1, 1, size=(n, 2)) * rng.choice([0.1, 3.0], size=(n, 2))
        lion, ball = (x[:, 0] > 0).astype(np.uint8), (x[:, 1] > 0).astype(np.uint8)
        return signal.Segments(x, {"lion": lion, "ball": ball, "lion&ball": lion & ball})

    train, test = quadrant(2000), quadrant(2000)
    read = signal.probe_targets(train, test, ("lion", "ball", "lion&ball"))
    assert list(read) == ["lion", "ball", "lion&ball", "lion&ball" + signal.CONJOINED]
    assert read["lion"]["ap"] > 0.95 and read["ball"]["ap"] > 0.95
    # scored against the conjunction's own truth, well above its linear probe
    assert read["lion&ball" + signal.CONJOINED]["positives"] == read["lion&ball"]["positives"]
    assert read["lion&ball" + signal.CONJOINED]["ap"] > read["lion&ball"]["ap"] + 0.05
    # without an atom's probe (one class), the product is not a number
    train.truth["ball"][:] = 1
    assert np.isnan(signal.probe_targets(train, test, ("lion", "ball", "lion&ball"))[
        "lion&ball" + signal.CONJOINED]["ap"])
    # a conjunction whose atoms are not probed has no product
    assert list(signal.probe_targets(train, test, ("lion&ball",))) == ["lion&ball"]


def test_a_conjunctions_better_read_out_is_its_perception():
    ladder = pd.DataFrame({"task": ["mutex"] * 4, "rung": ["perception"] * 4,
                           "target": ["lion", "ball", "lion&ball", "lion&ball" + signal.CONJOINED],
                           "score": [97.0, 96.0, 85.0, 93.0]})
    assert signal.losses(ladder, "mutex")["perception"] == pytest.approx(7.0)
    assert signal.losses(ladder.iloc[:3], "mutex")["perception"] == pytest.approx(15.0)


def test_losses_of_each_rung_and_the_largest_named():
    ladder = pd.DataFrame({
        "task": ["mutex"] * 6, "rung": ["perception", "perception", "strong supervision",
                                        "perfect perception", "perfect perception",
                                        "real features"],
        "score": [90.0, 60.0, 80.0, 70.0, 50.0, 20.0]})
    assert signal.losses(ladder, "mutex") == {"perception": 40.0, "supervision": 30.0,
                                              "features": 50.0}
    assert signal.largest_loss(ladder, "mutex") == (
        "On mutex, the most is lost between perfect perception and the real features (the best "
        "F1 of each), 50 points (against perception 40, supervision 30).")
    assert signal.largest_loss(ladder, "ordering") == "On ordering, no rung was measured."
