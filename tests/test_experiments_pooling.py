"""The feature sweep's candidates: the registered poolings among them compute the same vectors."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from test_features_support import make_dataset, write_video
from test_signal import lion_then_ball, write_traces

from timid.experiments import pooling
from timid.features.backbones import get_backbone
from timid.manifest import save_manifest

TINY = dict(input_size=64, frames_per_segment=2)


@pytest.fixture(scope="module")
def lite0():
    return get_backbone("efficientnet_lite0", **TINY)


def test_candidates_named_after_a_backbone_are_that_backbones_vectors(lite0, tmp_path):
    video = write_video(tmp_path / "v.mp4", 40)
    found = pooling.segment_descriptors(lite0, video)
    assert set(found) == set(pooling.CANDIDATES)
    dims = {name: array.shape[1] for name, array in found.items()}
    assert dims == {"head_mean": 1280, "head_mean+motion": 2560, "head_max": 1280,
                    "head_grid2": 5120, "head_grid3": 11520, "block4_max": 40,
                    "block4_grid5": 1000, "block10_max": 112, "block10_grid5": 2800}
    np.testing.assert_allclose(found["head_mean+motion"], lite0.extract_video(video),
                               rtol=1e-4, atol=1e-5)
    grid = get_backbone("efficientnet_lite0_grid", **TINY)
    np.testing.assert_allclose(found["block10_grid5"], grid.extract_video(video), rtol=1e-4, atol=1e-5)
    # maxima bound the means of the same map
    assert (found["head_max"] >= found["head_mean"] - 1e-5).all()


def test_the_table_scores_every_candidate_on_val_and_sorts_by_the_weakest_probe(tmp_path):
    manifest = make_dataset(tmp_path, episodes=4, n_frames=40, views=("top",))
    episodes = [dataclasses.replace(ep, task="mutex", split="train" if k < 2 else "val")
                for k, ep in enumerate(manifest.episodes)]
    manifest = dataclasses.replace(manifest, episodes=episodes)
    save_manifest(manifest, tmp_path)
    write_traces(tmp_path, manifest, lion_then_ball)
    table = pooling.pooling_table("unit", ["mutex"], 64, 2, tmp_path)
    assert len(table) == len(pooling.CANDIDATES) * 4
    assert set(table["target"]) == {"lion", "ball", "lion&ball", "lion&ball (product)"}
    both = table["target"].str.startswith("lion&ball")
    # each proposition by its better read-out, the candidate by its weakest proposition
    better_both = table[both].groupby("candidate")["val_ap"].max()
    atoms = table[~both].groupby("candidate")["val_ap"].min()
    weakest = np.minimum(better_both, atoms)
    assert (table["weakest_val_ap"] == table["candidate"].map(weakest)).all()
    assert table["weakest_val_ap"].is_monotonic_decreasing
