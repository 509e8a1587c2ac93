"""Checks of what the pipeline reads, `timid verify`, and repair by generate and extract."""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_features_support import make_dataset, write_video

from timid import paths
from timid.checks import check_labels, load_labels, load_npy, verify_dataset
from timid.cli import main
from timid.errors import TimidError
from timid.features.cache import extract_dataset, verify_features
from timid.features.config import FeatureConfig
from timid.features.format import OtherSettings, check_feature_entry
from timid.io import atomic_write_json, sha256_file
from timid.manifest import load_manifest, save_manifest

CONFIG = FeatureConfig(input_size=64, frames_per_segment=2, batch_size=16)


def checksummed_dataset(root, **kwargs):
    """A small dataset whose manifest records the sha256 of every file, as generate writes it."""
    manifest = make_dataset(root, **kwargs)
    base = paths.dataset_dir(manifest.name, root)
    for ep in manifest.episodes:
        atomic_write_json(paths.trace_path(manifest.name, ep.id, root), {"n_frames": ep.n_frames})
    manifest.files = {p.relative_to(base).as_posix(): sha256_file(p)
                      for p in sorted(base.rglob("*")) if p.is_file() and p.name != "manifest.json"}
    save_manifest(manifest, root)
    return manifest


@pytest.mark.parametrize("labels, match", [
    (np.zeros((4, 2), np.uint8), r"frame labels must be 1-D \(n_frames,\), got shape \(4, 2\)"),
    (np.zeros(8, np.float32), "frame labels must be integers 0 or 1, got dtype float32"),
    (np.array([0, 1, 7, 2, 1, 0, 0, 1]), r"frame labels must be 0 or 1, found \[2, 7\]"),
    (np.zeros(9, np.uint8), "9 frame labels, but the video has 8 frames"),
])
def test_bad_labels_are_named_errors(labels, match):
    with pytest.raises(TimidError, match=f"^labels.npy: {match}"):
        check_labels(labels, "labels.npy", n_frames=8)


def test_good_labels_come_back_as_uint8():
    out = check_labels(np.array([0, 1, 1, 0], dtype=np.int64), "x.npy", n_frames=4)
    assert out.dtype == np.uint8 and out.tolist() == [0, 1, 1, 0]


def test_unreadable_npy_files_are_named(tmp_path):
    text = tmp_path / "text.npy"
    text.write_text("hello")
    with pytest.raises(TimidError, match="text.npy: not a readable .npy array"):
        load_npy(text)
    np.save(tmp_path / "whole.npy", np.arange(1000))
    (tmp_path / "cut.npy").write_bytes((tmp_path / "whole.npy").read_bytes()[:300])
    with pytest.raises(TimidError, match="cut.npy: not a readable .npy array"):
        load_npy(tmp_path / "cut.npy")
    np.save(tmp_path / "objects.npy", np.array([{"a": 1}], dtype=object), allow_pickle=True)
    with pytest.raises(TimidError, match="objects.npy: not a readable .npy array"):
        load_labels(tmp_path / "objects.npy")
    with pytest.raises(TimidError, match="missing.npy: file not found"):
        load_npy(tmp_path / "missing.npy")


def feature_entry(tmp_path, array, **meta_changes):
    """A cache entry written by hand: the array and the JSON the cache would put beside it."""
    path = tmp_path / "ep__top.npy"
    np.save(path, array)
    meta = {"backbone": "b", "dim": 6, "T": 3, "crops": 1, "n_frames": 48, "segment_length": 16,
            "video_sha256": "abc"} | meta_changes
    (tmp_path / "ep__top.json").write_text(json.dumps(meta))
    return path


@pytest.mark.parametrize("array, changes, match", [
    (np.full((3, 6), np.nan, np.float32), {}, "ep__top.npy: features contain NaN"),
    (np.zeros((3, 5), np.float32), {}, "ep__top.npy: feature dimension 5, expected 6"),
    (np.zeros((2, 6), np.float32), {}, "ep__top.npy: 2 segments, expected 3"),
    (np.zeros((3, 6), np.float64), {}, "ep__top.npy: features must be float32, got dtype float64"),
    (np.zeros((3, 6), np.float32), {"n_frames": 40}, "ep__top.json: made from 40 frames"),
    (np.zeros((3, 6), np.float32), {"video_sha256": "old"}, "ep__top.json: made from another"),
    (np.zeros((3, 6), np.float32), {"crops": 5}, r"ep__top.npy: shape \(3, 6\) does not match"),
    (np.zeros((3, 6), np.float32), {"T": "3"}, "ep__top.json: feature metadata field 'T'"),
])
def test_bad_feature_entries_are_named_errors(tmp_path, array, changes, match):
    path = feature_entry(tmp_path, array, **changes)
    with pytest.raises(TimidError, match=match):
        check_feature_entry(path, n_frames=48, video_sha256="abc")


def test_a_sound_entry_passes_and_other_settings_are_told_apart(tmp_path):
    path = feature_entry(tmp_path, np.ones((3, 6), np.float32))
    assert check_feature_entry(path, {"backbone": "b", "dim": 6, "crops": 1, "segment_length": 16},
                               48, "abc").shape == (1, 3, 6)
    with pytest.raises(OtherSettings, match="dim: cached 6, requested 7"):
        check_feature_entry(path, {"backbone": "b", "dim": 7, "crops": 1, "segment_length": 16})
    (tmp_path / "ep__top.json").write_text("[1, 2]")
    with pytest.raises(TimidError, match="ep__top.json: feature metadata must be a JSON object"):
        check_feature_entry(path)


def test_verify_dataset_lists_every_bad_file_and_nothing_else(tmp_path):
    manifest = checksummed_dataset(tmp_path, episodes=3, n_frames=40)
    assert verify_dataset(manifest, tmp_path) == []
    np.save(paths.labels_path("unit", "ep000", tmp_path), np.zeros(45, np.uint8))
    np.save(paths.labels_path("unit", "ep001", tmp_path), np.full(40, 3, np.uint8))
    write_video(paths.video_path("unit", "ep002", "top", tmp_path), 40, seed=42)  # replaced
    paths.video_path("unit", "ep002", "side_a", tmp_path).write_text("not a video")
    paths.trace_path("unit", "ep001", tmp_path).unlink()
    problems = verify_dataset(load_manifest("unit", tmp_path), tmp_path)
    found = {p.path.name: (p.episode, p.error.split(": ", 1)[1]) for p in problems}
    assert found == {
        "ep000.npy": ("ep000", "45 frame labels, but the video has 40 frames"),
        "ep001.npy": ("ep001", "frame labels must be 0 or 1, found [3]"),
        "ep001.json": ("ep001", "file not found"),
        "ep002__top.mp4": ("ep002", "sha256 differs from the manifest"),
        "ep002__side_a.mp4": ("ep002", "not a readable video (OpenCV could not open it)"),
    }
    assert all(p.error.startswith(str(p.path)) for p in problems)


def test_verify_command_exit_status_and_listing(tmp_path, capsys):
    checksummed_dataset(tmp_path, episodes=1, n_frames=40)
    assert main(["verify", "--dataset", "unit", "--data-root", str(tmp_path)]) == 0
    assert "unit: 0 bad of 4 files checked" in capsys.readouterr().out
    labels = paths.labels_path("unit", "ep000", tmp_path)
    np.save(labels, np.zeros(39, np.uint8))
    assert main(["verify", "--dataset", "unit", "--data-root", str(tmp_path)]) == 1
    out = capsys.readouterr().out.splitlines()
    assert out == [f"{labels}: 39 frame labels, but the video has 40 frames",
                   "unit: 1 bad of 4 files checked"]
    assert main(["verify", "--dataset", "none", "--data-root", str(tmp_path)]) == 2
    assert "none/manifest.json: no manifest" in capsys.readouterr().err


def test_extract_redoes_exactly_the_bad_entries_with_identical_results(tmp_path):
    checksummed_dataset(tmp_path, episodes=2, n_frames=40)
    extract_dataset("unit", CONFIG, root=tmp_path, progress=False)
    feature = {key: paths.feature_path("unit", CONFIG.backbone, *key.split("__"), tmp_path)
               for key in ("ep000__top", "ep000__side_a", "ep001__top", "ep001__side_a")}
    original = {key: path.read_bytes() for key, path in feature.items()}
    original_meta = paths.metadata_path(feature["ep001__top"]).read_bytes()
    nan = np.load(feature["ep000__top"])
    nan[1, 3] = np.nan
    np.save(feature["ep000__top"], nan)
    np.save(feature["ep000__side_a"], np.load(feature["ep000__side_a"])[:, :7])
    paths.metadata_path(feature["ep001__top"]).write_text("{half a JSON")
    assert {p.path.name for p in verify_features("unit", CONFIG, tmp_path)} == {
        "ep000__top.npy", "ep000__side_a.npy", "ep001__top.json", "mutex.npy", "ordering.npy"}
    summary = extract_dataset("unit", CONFIG, root=tmp_path, progress=False)
    assert summary["extracted"] == ["ep000__side_a", "ep000__top", "ep001__top"]
    assert summary["skipped"] == ["ep001__side_a"] and len(summary["repaired"]) == 3
    assert {key: path.read_bytes() for key, path in feature.items()} == original
    assert paths.metadata_path(feature["ep001__top"]).read_bytes() == original_meta
    assert [p.path.name for p in verify_features("unit", CONFIG, tmp_path)] == [
        "mutex.npy", "ordering.npy"]  # no prompt features extracted here


def test_generate_redoes_only_the_episodes_with_bad_files(tmp_path, capsys, monkeypatch):
    from timid.commands import generate as command

    redone = []
    monkeypatch.setattr("timid.sim.generate.generate_dataset",
                        lambda profile, root, **kw: redone.extend(
                            ep.id for ep in load_manifest("unit", root).episodes
                            if not paths.trace_path("unit", ep.id, root).exists())
                        or load_manifest("unit", root))
    monkeypatch.setattr("timid.sim.generate.generation_key", lambda config, seed: "r")
    manifest = checksummed_dataset(tmp_path, episodes=3, n_frames=40)
    manifest.config = {"generation_key": "r"}
    save_manifest(manifest, tmp_path)
    np.save(paths.labels_path("unit", "ep001", tmp_path), np.full(40, 7, np.uint8))
    profile = type("P", (), {"name": "unit", "dataset": None})()
    problems = command.reopen_bad_episodes(profile, 0, tmp_path)
    assert problems == [f"{paths.labels_path('unit', 'ep001', tmp_path)}: frame labels must be "
                        "0 or 1, found [7]"]
    assert [p.name for p in sorted(paths.dataset_dir("unit", tmp_path).glob("traces/*"))] == [
        "ep000.json", "ep002.json"]
    assert command.reopen_bad_episodes(profile, 1, tmp_path) == []  # another seed: left alone
