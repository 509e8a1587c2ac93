"""The features chapter's segment table: first-crop features of every view read from the cache,
each segment labelled by the majority of its 16 frame labels (ties positive)."""

from __future__ import annotations

import numpy as np
from test_data import BACKBONE, make_feature_tree

from timid import paths
from timid.viz.features import segment_table


def test_segment_table_is_the_first_crop_of_every_view_with_majority_labels(tmp_path):
    manifest = make_feature_tree(tmp_path, views=("top", "side_a"), crops=3)
    episodes = manifest.select(task="mutex")
    missing = paths.feature_path("synth", BACKBONE, episodes[0].id, "side_a", tmp_path)
    missing.unlink()  # a video that failed to extract: skipped
    features, labels, cameras = segment_table("synth", BACKBONE, "mutex", root=tmp_path)
    rows, expected, filmed = [], [], []
    for episode in episodes:
        frames = np.load(paths.labels_path("synth", episode.id, tmp_path))
        majority = (frames.reshape(-1, 16).sum(1) >= 8).astype(int)  # n_frames: whole segments
        for view in episode.views:
            path = paths.feature_path("synth", BACKBONE, episode.id, view, tmp_path)
            if path.exists():
                rows.append(np.load(path)[0])
                expected.append(majority)
                camera = view if episode.domain == "sim" else f"{view} ({episode.domain})"
                filmed += [camera] * len(majority)
    np.testing.assert_array_equal(features, np.concatenate(rows))
    np.testing.assert_array_equal(labels, np.concatenate(expected))
    assert cameras.tolist() == filmed and {"top", "side_a", "top (shifted)"} <= set(filmed)
    assert len(rows) == 2 * len(episodes) - 1 and labels.any() and not labels.all()
