"""The propositions backbone: EfficientNet-Lite0's grid read by probes fitted on the train split."""

from __future__ import annotations

import dataclasses
import json
import os

import numpy as np
import pytest
import torch
from test_features_support import make_dataset
from test_signal import lion_then_ball, write_traces

from timid import paths
from timid.errors import TimidError
from timid.features.backbones import get_backbone
from timid.features.cache import extract_dataset, read_features
from timid.features.config import FeatureConfig
from timid.features.propositions import BASE, conjoined, head_path, load_head, probed
from timid.features.trace import DIM, PROPOSITIONS, embedding, proposition_shares

CONFIG = FeatureConfig(backbone="propositions", input_size=64, frames_per_segment=2)


@pytest.fixture(scope="module")
def extracted(tmp_path_factory):
    root = tmp_path_factory.mktemp("propositions")
    manifest = make_dataset(root, episodes=2, n_frames=48)
    write_traces(root, manifest, lion_then_ball)
    summary = extract_dataset("unit", CONFIG, root=root, progress=False)
    return root, manifest, summary


def test_both_at_once_is_read_as_the_product_of_its_atoms_not_by_a_probe_of_its_own():
    assert conjoined(PROPOSITIONS) == {"lion&ball": ("lion", "ball")}
    assert probed(PROPOSITIONS) == ("lion", "ball", "lion2", "ball2")
    assert conjoined(("lion&ball", "lion")) == {} and probed(("grip", "held")) == ("grip", "held")


def test_features_are_the_embedded_probabilities_of_probes_on_the_grid(extracted):
    root, manifest, summary = extracted
    assert len(summary["extracted"]) == 4 and not summary["failed"]
    assert summary["metadata"]["dim"] == DIM
    probes, meta = load_head(head_path("unit", root))
    assert meta["base"]["backbone"] == BASE and meta["base"]["input_size"] == 64
    assert meta["propositions"] == list(PROPOSITIONS) and probes.weight.shape[0] == 4
    w = embedding().weight.detach().numpy().T  # (5, DIM)
    for episode in manifest.episodes:
        for view in episode.views:
            grid = read_features(paths.feature_path("unit", BASE, episode.id, view, root), BASE)[0]
            ours = read_features(paths.feature_path("unit", "propositions", episode.id, view, root))
            logits = grid @ probes.weight.detach().numpy().T + probes.bias.detach().numpy()
            lion, ball, lion2, ball2 = (1 / (1 + np.exp(-logits))).T
            p = np.stack([lion, ball, lion * ball, lion2, ball2], axis=1)  # PROPOSITIONS' order
            np.testing.assert_allclose(ours[0], p @ w, rtol=1e-4, atol=1e-4)


def test_probes_fit_the_train_truth_and_a_proposition_never_held_is_a_constant(extracted):
    root, manifest, _ = extracted
    probes, meta = load_head(head_path("unit", root))
    assert meta["positives"]["lion2"] == 0 and meta["positives"]["lion"] > 0
    lion, lion2 = probed(PROPOSITIONS).index("lion"), probed(PROPOSITIONS).index("lion2")
    assert not probes.weight[lion2].any() and probes.bias[lion2] < -20
    for k, episode in enumerate(manifest.episodes):
        held = proposition_shares([sorted(lion_then_ball(k, i)) for i in range(48)]) >= 0.5
        grid = torch.from_numpy(read_features(
            paths.feature_path("unit", BASE, episode.id, "top", root), BASE)[0])
        probability = torch.sigmoid(probes(grid))[:, lion].detach().numpy()
        # fitted on these very segments: each segment's lion probability is on its side of 1/2
        np.testing.assert_array_equal(probability >= 0.5, held[:, lion])


def test_pixels_give_what_the_cached_grid_gives(extracted):
    root, manifest, _ = extracted
    backbone = get_backbone("propositions", str(head_path("unit", root)), input_size=64,
                            frames_per_segment=2)
    episode = manifest.episodes[1]
    direct = backbone.extract_video(paths.video_path("unit", episode.id, "side_a", root))
    cached = read_features(paths.feature_path("unit", "propositions", episode.id, "side_a", root))
    np.testing.assert_allclose(direct, cached[0], rtol=1e-3, atol=1e-3)
    # the monitor's way: frames embedded one by one, a segment pooled outside inference mode
    frames = np.zeros((2, 64, 64, 3), dtype=np.uint8)
    vector = backbone.pool_segment(backbone.embed_images(frames))  # (crops, frames, 2800) -> (crops, D)
    assert vector.numpy().shape == (1, DIM)


def test_the_head_is_refitted_only_when_the_train_truth_changes(tmp_path):
    manifest = make_dataset(tmp_path, episodes=2, n_frames=48)
    write_traces(tmp_path, manifest, lion_then_ball)
    extract_dataset("unit", CONFIG, root=tmp_path, progress=False)
    head = head_path("unit", tmp_path)
    stamp = head.stat().st_mtime_ns
    os.utime(head, ns=(stamp - 10**9, stamp - 10**9))
    again = extract_dataset("unit", CONFIG, root=tmp_path, progress=False)
    assert again["extracted"] == [] and head.stat().st_mtime_ns == stamp - 10**9
    write_traces(tmp_path, manifest, lambda k, i: {"lion", "ball"} if i < 24 else set())
    redone = extract_dataset("unit", CONFIG, root=tmp_path, progress=False, overwrite=True)
    assert head.stat().st_mtime_ns != stamp - 10**9 and len(redone["extracted"]) == 4


def test_a_missing_foreign_or_broken_head_is_a_clear_error(extracted, tmp_path):
    root, _, _ = extracted
    with pytest.raises(TimidError, match="needs its fitted head"):
        get_backbone("propositions", None, input_size=64, frames_per_segment=2)
    with pytest.raises(TimidError, match="fitted on grid features made with"):
        get_backbone("propositions", str(head_path("unit", root)), input_size=96,
                     frames_per_segment=2)
    broken = tmp_path / "head.npz"
    broken.write_bytes(b"not an npz")
    with pytest.raises(TimidError, match=f"{broken}: not a fitted propositions head"):
        get_backbone("propositions", str(broken), input_size=64, frames_per_segment=2)


def test_no_train_trace_is_an_error_naming_the_file(tmp_path):
    make_dataset(tmp_path, episodes=2, n_frames=48)
    with pytest.raises(TimidError, match=r"trace.*no per-frame 'propositions'"):
        extract_dataset("unit", dataclasses.replace(CONFIG), root=tmp_path, progress=False)


def test_the_arm_s_own_propositions_are_probed(tmp_path):
    manifest = make_dataset(tmp_path, episodes=2, n_frames=48)
    write_traces(tmp_path, manifest, lambda k, i: {"grip"} | ({"held"} if i >= 24 else set()))
    summary = extract_dataset("unit", CONFIG, root=tmp_path, progress=False)
    probes, meta = load_head(head_path("unit", tmp_path))
    assert meta["propositions"] == ["grip", "held"] and probes.weight.shape[0] == 2
    assert summary["metadata"]["dim"] == DIM and not summary["failed"]


def test_a_head_of_the_older_format_is_refused_by_name_and_fitted_again(tmp_path):
    manifest = make_dataset(tmp_path, episodes=2, n_frames=48)
    write_traces(tmp_path, manifest, lion_then_ball)
    extract_dataset("unit", CONFIG, root=tmp_path, progress=False)
    head = head_path("unit", tmp_path)
    with np.load(head) as data:  # the older format: a probe of every proposition, no "probed"
        meta = json.loads(str(data["meta"]))
        del meta["probed"]
        weight, bias = np.zeros((5, data["weight"].shape[1]), np.float32), np.zeros(5, np.float32)
    np.savez(head, weight=weight, bias=bias, meta=np.array(json.dumps(meta)))
    with pytest.raises(TimidError, match=f"{head}: a head that probes .*extract again"):
        load_head(head)
    extract_dataset("unit", CONFIG, root=tmp_path, progress=False)
    assert load_head(head)[1]["probed"] == list(probed(PROPOSITIONS))
