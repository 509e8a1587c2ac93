"""Data module over cached features: synthetic trees with a planted mistake signal.

``make_feature_tree`` is imported by the other training tests: it writes a
manifest, frame labels, features (with their JSON) and prompt features the way
the dataset and feature stages do, with a signal on the mistake segments.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from timid import paths
from timid.data import (
    FeatureDataset,
    LoadedVideo,
    VideoDataModule,
    collate_padded,
    feature_statistics,
    load_training_data,
    manifest_videos,
    uniform_bins,
)
from timid.errors import TimidError
from timid.features.cache import check_features
from timid.features.segments import segment_labels
from timid.io import atomic_save_npy, atomic_write_json
from timid.manifest import Episode, Manifest, save_manifest

BACKBONE, ENCODER = "fakenet", "fakeprompt"
SPLITS = {"train": 8, "val": 4, "test": 4}


def make_feature_tree(root, dataset="synth", tasks=("mutex",), dim=16, text_dim=8, views=("top",),
                      crops=1, seed=0, per_split=None, segment_length=16, signal=3.0,
                      backbone=BACKBONE, encoder=ENCODER, segments=(20, 30)):
    """Write a small generated-and-extracted dataset under ``root`` (each video of
    ``segments[0]`` to ``segments[1] - 1`` segments); returns the manifest."""
    rng = np.random.default_rng(seed)
    episodes = []
    for task in tasks:
        for split, count in (per_split or SPLITS).items():
            for domain in (("sim", "shifted") if split == "test" else ("sim",)):
                for i in range(count if domain == "sim" else 2):
                    episodes.append(Episode(id=f"{task}-{split}-{domain}-{i:02d}", task=task,
                                            layout=0, domain=domain, label=i % 2, split=split,
                                            n_frames=int(rng.integers(*segments)) * segment_length,
                                            fps=16, views=tuple(views)))
    manifest = Manifest(name=dataset, config={}, episodes=episodes, seed=seed)
    save_manifest(manifest, root)
    for ep in episodes:
        frames = np.zeros(ep.n_frames, dtype=np.uint8)
        if ep.label:
            start = int(rng.integers(0, ep.n_frames // 2))
            frames[start:start + ep.n_frames // 4] = 1
        atomic_save_npy(paths.labels_path(dataset, ep.id, root), frames)
        truth = segment_labels(frames, segment_length)
        for view in ep.views:
            feats = rng.normal(size=(crops, len(truth), dim)).astype(np.float32)
            feats[:, truth == 1, :4] += signal
            out = paths.feature_path(dataset, backbone, ep.id, view, root)
            atomic_save_npy(out, feats[0] if crops == 1 else feats)
            atomic_write_json(out.with_suffix(".json"), {
                "backbone": backbone, "dim": dim, "weights": "random", "input_size": 32,
                "frames_per_segment": 2, "crops": crops, "segment_length": segment_length,
                "fps": ep.fps, "n_frames": ep.n_frames, "T": len(truth)})
    for task in tasks:
        atomic_save_npy(paths.prompt_feature_path(dataset, encoder, task, root),
              rng.normal(size=(2, text_dim)).astype(np.float32))
    return manifest


def test_items_follow_manifest_splits_and_domains(tmp_path):
    make_feature_tree(tmp_path, views=("top", "side_a"))
    data = load_training_data("synth", "mutex", BACKBONE, ENCODER, tmp_path)
    assert len(data.train) == 2 * SPLITS["train"] and len(data.val) == 2 * SPLITS["val"]
    assert set(data.tests) == {"sim", "shifted"}
    assert len(data.tests["shifted"]) == 4 and all(i.domain == "shifted" for i in data.tests["shifted"])
    assert data.feature_dim == 16 and data.prompts.shape == (2, 8)
    assert data.feature_meta["backbone"] == BACKBONE and data.feature_meta["prompt_encoder"] == ENCODER
    assert {i.key.split("__")[1] for i in data.train} == {"top", "side_a"}


def test_training_batches_are_padded_with_lengths(tmp_path):
    make_feature_tree(tmp_path, crops=3)
    items = manifest_videos("synth", "mutex", "train", BACKBONE, tmp_path)
    dataset = FeatureDataset(items, training=True, max_seqlen=200)
    batch = collate_padded([dataset[0], dataset[1], dataset[2]])
    lengths = [items[i].load_features().shape[1] for i in range(3)]
    assert batch["lengths"].tolist() == lengths
    assert batch["features"].shape == (3, max(lengths), 16)
    assert torch.all(batch["features"][0, lengths[0]:] == 0)
    eval_sample = FeatureDataset(items, training=False, max_seqlen=200)[0]
    assert eval_sample["features"].shape == (3, lengths[0], 16)


def test_training_picks_one_crop_of_the_video(tmp_path):
    make_feature_tree(tmp_path, crops=3)
    item = manifest_videos("synth", "mutex", "train", BACKBONE, tmp_path)[0]
    crops = item.load_features()
    sample = FeatureDataset([item], training=True, max_seqlen=200)[0]["features"].numpy()
    assert any(np.array_equal(sample, crop) for crop in crops)


def test_features_are_read_once_while_they_fit_and_stay_as_read(tmp_path, monkeypatch):
    import timid.data.loaders as data_module

    make_feature_tree(tmp_path, crops=2)
    items = manifest_videos("synth", "mutex", "train", BACKBONE, tmp_path)[:3]
    reads, read = [], type(items[0]).load_features
    monkeypatch.setattr(type(items[0]), "load_features", lambda self: reads.append(self.key) or read(self))
    room = items[0].load_features().nbytes + items[1].load_features().nbytes
    reads.clear()
    monkeypatch.setattr(data_module, "KEPT_FEATURE_BYTES", room)  # for the first two videos
    dataset = FeatureDataset(items, training=False, max_seqlen=200)
    for _ in range(3):
        for index in range(3):
            sample = dataset[index]["features"]
            sample.add_(1.0)  # a caller's change never reaches the kept features
    assert reads.count(items[0].key) == reads.count(items[1].key) == 1
    assert reads.count(items[2].key) == 3  # no room left: read every time
    np.testing.assert_array_equal(dataset[0]["features"].numpy(), items[0].load_features())


def test_feature_statistics_are_the_mean_and_std_of_every_segment_and_crop():
    rng = np.random.default_rng(3)
    arrays = [rng.normal(5.0, 0.1, size=(2, 7, 4)), rng.normal(5.0, 0.1, size=(2, 3, 4))]
    arrays[1][:, :, 3] = arrays[0][:, :, 3] = 2.0  # a constant dimension: std floored at 1e-3
    items = [LoadedVideo(f"v{i}", 0, a.astype(np.float32)) for i, a in enumerate(arrays)]
    rows = np.concatenate([a.reshape(-1, 4) for a in arrays]).astype(np.float32).astype(np.float64)
    mean, std = feature_statistics(items)
    np.testing.assert_allclose(mean, rows.mean(0), rtol=1e-6)
    np.testing.assert_allclose(std[:3], rows.std(0)[:3], rtol=1e-4)  # ~0.1, not the RMS ~5
    assert std[3] == np.float32(1e-3) and mean.dtype == std.dtype == np.float32


def test_uniform_bins_average_long_videos():
    features = np.arange(10, dtype=np.float32)[:, None]
    binned = uniform_bins(features, 5)
    assert binned[:, 0].tolist() == [0.5, 2.5, 4.5, 6.5, 8.5]
    assert uniform_bins(features, 20) is features


def test_datamodule_loaders(tmp_path):
    make_feature_tree(tmp_path)
    data = load_training_data("synth", "mutex", BACKBONE, ENCODER, tmp_path)
    module = VideoDataModule(data, batch_size=4, max_seqlen=200, dim=16)
    assert len(module.train_dataloader()) == 2
    assert len(module.val_dataloader()) == SPLITS["val"]
    assert [len(loader) for loader in module.test_dataloader()] == [4, 2]


def test_items_carry_their_video_path_and_frames_loaders_give_items(tmp_path):
    make_feature_tree(tmp_path)
    data = load_training_data("synth", "mutex", BACKBONE, ENCODER, tmp_path)
    item = data.train[0]
    assert item.video_path == paths.video_path("synth", *item.key.split("__"), tmp_path)
    module = VideoDataModule(data, batch_size=3, inputs="frames")
    batch = next(iter(module.train_dataloader()))
    assert len(batch["items"]) == 3 and batch["labels"].tolist() == [i.label for i in batch["items"]]
    (val,) = [next(iter(module.val_dataloader()))["items"]]
    assert val == [data.val[0]]
    with pytest.raises(ValueError, match="inputs must be"):
        VideoDataModule(data, batch_size=3, inputs="pixels")


def test_features_and_labels_of_different_lengths(tmp_path):
    make_feature_tree(tmp_path)
    item = manifest_videos("synth", "mutex", "train", BACKBONE, tmp_path)[0]
    np.save(item.feature_file, np.zeros((3, 16), dtype=np.float32))
    with pytest.raises(TimidError, match=r"__top.npy: 3 segments, expected \d+"):
        item.load_features()
    meta_file = item.feature_file.with_suffix(".json")
    meta = json.loads(meta_file.read_text())
    meta_file.write_text(json.dumps(meta | {"T": 3, "n_frames": 48}))  # a JSON true to the array
    with pytest.raises(TimidError, match="different lengths"):
        item.load_features()


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_nan_or_infinite_features(tmp_path, bad):
    make_feature_tree(tmp_path)
    item = manifest_videos("synth", "mutex", "train", BACKBONE, tmp_path)[0]
    features = np.load(item.feature_file)
    features[1, 2] = bad
    np.save(item.feature_file, features)
    with pytest.raises(TimidError, match="NaN or infinite"):
        item.load_features()


def test_wrong_feature_shape_and_dimension():
    with pytest.raises(TimidError, match="must be"):
        check_features(np.zeros(5), "x.npy")
    with pytest.raises(TimidError, match="dimension 4, expected 8"):
        check_features(np.zeros((3, 4)), "x.npy", dim=8)


def test_empty_split_names_it(tmp_path):
    make_feature_tree(tmp_path, per_split={"train": 4, "test": 2})
    with pytest.raises(TimidError, match="val split is empty"):
        load_training_data("synth", "mutex", BACKBONE, ENCODER, tmp_path)
    with pytest.raises(TimidError, match="task 'ordering'.*train split is empty"):
        load_training_data("synth", "ordering", BACKBONE, ENCODER, tmp_path)


def test_missing_features_and_prompts_name_the_file(tmp_path):
    make_feature_tree(tmp_path)
    paths.prompt_feature_path("synth", ENCODER, "mutex", tmp_path).unlink()
    with pytest.raises(FileNotFoundError, match="mutex.npy: no prompt features"):
        load_training_data("synth", "mutex", BACKBONE, ENCODER, tmp_path)
    item = manifest_videos("synth", "mutex", "train", BACKBONE, tmp_path)[0]
    item.feature_file.unlink()
    with pytest.raises(FileNotFoundError, match="no features"):
        item.load_features()


def make_release_tree(root, train_videos=10, test_videos=4, crops=2, steps=12, seed=0):
    """A miniature of the authors' release layout (I3D 1024-d crops, CLIP 512-d prompts)."""
    rng = np.random.default_rng(seed)
    folder = root / "release" / "mutex"
    folder.mkdir(parents=True)
    labels, lists, gt = {}, {"train": [], "test": []}, []
    for split, count in (("train", train_videos), ("test", test_videos)):
        for v in range(count):
            episode = f"{split}{v:03d}"
            labels[episode] = v % 2
            frames = np.zeros(16 * steps, dtype=np.int64)
            if v % 2:
                frames[16 * 3:16 * 6] = 1
            if split == "test":
                gt.append(frames)
            for crop in range(crops):
                name = f"episode_{episode}_i3d_{crop}.npy"
                lists[split].append(name)
                features = rng.normal(size=(steps, 1024)).astype(np.float32)
                features[3:6, :8] += 3.0 * (v % 2)
                np.save(folder / name, features)
    (folder / "train_list.list").write_text("\n".join(lists["train"]) + "\n")
    (folder / "test_list.list").write_text("\n".join(lists["test"]) + "\n")
    np.save(folder / "gt.npy", np.concatenate(gt))
    np.save(folder / "mutex-prompt.npy", rng.normal(size=(2, 512)).astype(np.float32))
    atomic_write_json(root / "release" / "video_labels.json", {"mutex": labels})


def test_release_adapter_gives_the_same_items(tmp_path):
    make_release_tree(tmp_path)
    data = load_training_data("release:mutex", "mutex", BACKBONE, ENCODER, tmp_path)
    assert (len(data.train), len(data.val)) == (8, 2)
    assert sorted(v.label for v in data.val) == [0, 1]  # stratified
    assert set(data.tests) == {"sim"} and len(data.tests["sim"]) == 4
    test_item = data.tests["sim"][1]
    assert test_item.load_features().shape == (2, 12, 1024)
    assert test_item.load_frame_labels().sum() == 48 and data.train[0].load_frame_labels() is None
    assert data.prompts.shape == (2, 512) and data.feature_meta["backbone"] == "i3d"
    sample = FeatureDataset(data.train, training=True, max_seqlen=8)[0]
    assert sample["features"].shape == (8, 1024)  # one crop, 12 segments averaged into 8 bins
    with pytest.raises(TimidError, match="does not match task"):
        load_training_data("release:mutex", "ordering", BACKBONE, ENCODER, tmp_path)
