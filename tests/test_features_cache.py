"""The feature cache: layout and JSON, skipping, mismatches, bad videos, DDP shards, prompts."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess

import numpy as np
import pytest
from test_features_support import make_dataset, write_video

from timid import paths
from timid.errors import TimidError
from timid.features.cache import (
    extract_dataset,
    extract_prompts,
    load_prompt_features,
    metadata_path,
    read_features,
    write_prompt_features,
)
from timid.features.config import FeatureConfig
from timid.features.prompts import get_prompt_encoder
from timid.features.segments import num_segments

CONFIG = FeatureConfig(input_size=64, frames_per_segment=2, batch_size=16, precision="fp32")
BACKBONE = CONFIG.backbone


def _array(root, key, dataset="unit"):
    episode, view = key.split("__")
    return paths.feature_path(dataset, BACKBONE, episode, view, root)


def test_extracts_every_video_with_a_json_and_skips_on_rerun(tmp_path):
    manifest = make_dataset(tmp_path, episodes=2, n_frames=40)
    summary = extract_dataset("unit", CONFIG, root=tmp_path, progress=False)
    keys = sorted(k for ep in manifest.episodes for k in ep.video_keys())
    assert summary["extracted"] == keys and not summary["failed"] and summary["videos"] == 4
    assert summary["video_frames"] == 4 * 40
    for key in keys:
        meta = json.loads(metadata_path(_array(tmp_path, key)).read_text())
        assert meta["T"] == num_segments(40) and meta["n_frames"] == 40 and meta["fps"] == 8
        assert meta["dim"] == 2560 and meta["backbone"] == BACKBONE and meta["crops"] == 1
        features = read_features(_array(tmp_path, key), BACKBONE)
        assert features.shape == (1, meta["T"], meta["dim"])
    before = {k: _array(tmp_path, k).stat().st_mtime_ns for k in keys}
    again = extract_dataset("unit", CONFIG, root=tmp_path, progress=False)
    assert again["skipped"] == keys and again["extracted"] == []
    assert {k: _array(tmp_path, k).stat().st_mtime_ns for k in keys} == before


def test_disagreeing_cache_is_an_error_unless_overwritten(tmp_path):
    make_dataset(tmp_path, episodes=1)
    extract_dataset("unit", CONFIG, root=tmp_path, progress=False)
    first = np.load(_array(tmp_path, "ep000__top"))
    other = dataclasses.replace(CONFIG, frames_per_segment=4)
    with pytest.raises(TimidError, match="frames_per_segment: cached 2, requested 4"):
        extract_dataset("unit", other, root=tmp_path, progress=False)
    np.testing.assert_array_equal(np.load(_array(tmp_path, "ep000__top")), first)
    summary = extract_dataset("unit", other, root=tmp_path, progress=False, overwrite=True)
    assert len(summary["extracted"]) == 2
    meta = json.loads(metadata_path(_array(tmp_path, "ep000__top")).read_text())
    assert meta["frames_per_segment"] == 4


def test_rerun_with_overwrite_gives_identical_arrays(tmp_path):
    make_dataset(tmp_path, episodes=1)
    extract_dataset("unit", CONFIG, root=tmp_path, progress=False)
    first = np.load(_array(tmp_path, "ep000__side_a"))
    _array(tmp_path, "ep000__side_a").unlink()  # an array without its JSON partner is redone
    metadata_path(_array(tmp_path, "ep000__side_a")).unlink()
    extract_dataset("unit", CONFIG, root=tmp_path, progress=False)
    np.testing.assert_array_equal(np.load(_array(tmp_path, "ep000__side_a")), first)


def test_a_changed_video_is_extracted_again(tmp_path):
    make_dataset(tmp_path, episodes=1)
    extract_dataset("unit", CONFIG, root=tmp_path, progress=False)
    write_video(paths.video_path("unit", "ep000", "top", tmp_path), 40, seed=99)
    summary = extract_dataset("unit", CONFIG, root=tmp_path, progress=False)
    assert summary["extracted"] == ["ep000__top"] and summary["skipped"] == ["ep000__side_a"]


def test_bad_videos_are_reported_skipped_and_never_written(tmp_path):
    make_dataset(tmp_path, episodes=3)
    broken = paths.video_path("unit", "ep001", "top", tmp_path)
    broken.write_bytes(b"not an mp4 at all" * 100)
    short = paths.video_path("unit", "ep002", "side_a", tmp_path)
    write_video(short, 20)  # manifest says 40 frames
    paths.video_path("unit", "ep002", "top", tmp_path).unlink()
    summary = extract_dataset("unit", CONFIG, root=tmp_path, progress=False)
    failed = {f["video"]: f["error"] for f in summary["failed"]}
    assert set(failed) == {"ep001__top", "ep002__side_a", "ep002__top"}
    assert "not a readable video" in failed["ep001__top"] and str(broken) in failed["ep001__top"]
    assert "decoded 20 frames, the manifest says 40" in failed["ep002__side_a"]
    assert "video not found" in failed["ep002__top"]
    assert len(summary["extracted"]) == 3
    for key in failed:
        assert not _array(tmp_path, key).exists()
        assert not metadata_path(_array(tmp_path, key)).exists()


def test_read_features_checks_the_json(tmp_path):
    make_dataset(tmp_path, episodes=1)
    extract_dataset("unit", CONFIG, root=tmp_path, progress=False)
    path = _array(tmp_path, "ep000__top")
    with pytest.raises(TimidError, match="features of backbone 'efficientnet_lite0', not 'other'"):
        read_features(path, "other")
    np.save(path, np.zeros((2, 2560), np.float32))
    with pytest.raises(TimidError, match=r"ep000__top.npy: 2 segments, expected \d+"):
        read_features(path, BACKBONE)
    with pytest.raises(FileNotFoundError, match="timid extract"):
        read_features(_array(tmp_path, "ep009__top"), BACKBONE)


def test_missing_manifest_is_a_clear_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="manifest"):
        extract_dataset("nothing", CONFIG, root=tmp_path, progress=False)


def test_two_ddp_processes_write_the_same_features_as_one(tmp_path):
    # each rank runs one thread instead of two, so float sums may differ in the last bits
    make_dataset(tmp_path / "one", episodes=2)
    make_dataset(tmp_path / "two", episodes=2)
    workdir = paths.features_dir("unit", BACKBONE, tmp_path / "two")
    dead = subprocess.Popen(["true"])
    dead.wait()
    (workdir / f".timid-jobs-{dead.pid}-abc" / "rank0.json").parent.mkdir(parents=True)
    (workdir / f".timid-jobs-{os.getppid()}-abc").mkdir()  # a live run's folder stays
    single = extract_dataset("unit", CONFIG, root=tmp_path / "one", progress=False)
    double = extract_dataset("unit", CONFIG, root=tmp_path / "two", devices=2, progress=False)
    assert [p.name for p in workdir.glob(".timid-jobs-*")] == [f".timid-jobs-{os.getppid()}-abc"]
    assert double["extracted"] == single["extracted"] and len(double["extracted"]) == 4
    for key in single["extracted"]:
        np.testing.assert_allclose(np.load(_array(tmp_path / "two", key)),
                                   np.load(_array(tmp_path / "one", key)), rtol=1e-3, atol=1e-4)


def test_prompt_features_of_both_tasks(tmp_path):
    written = extract_prompts("unit", "minilm", ["mutex", "ordering"], root=tmp_path)
    from timid.specs import TASKS

    for task, path in written.items():
        assert path == paths.prompt_feature_path("unit", "minilm", task, tmp_path)
        pair = load_prompt_features("unit", "minilm", task, tmp_path)
        assert pair.shape == (2, 384)
        meta = json.loads(metadata_path(path).read_text())
        assert (meta["prompt"], meta["mistake_prompt"]) == (TASKS[task].prompt,
                                                           TASKS[task].mistake_prompt)
    with pytest.raises(TimidError, match="unknown task"):
        extract_prompts("unit", "minilm", ["juggling"], root=tmp_path)


def test_empty_prompt_is_an_error_and_writes_nothing(tmp_path):
    path = tmp_path / "p.npy"
    with pytest.raises(ValueError, match="empty"):
        write_prompt_features(path, get_prompt_encoder("minilm"), "robot IN lion", "")
    assert not path.exists()


def test_extraction_leaves_the_callers_torch_thread_count_as_it_was(tmp_path):
    """A training after an extraction in the same process must run with the threads it had
    (test_determinism's 2-worker extraction left the suite at 1 thread, and the exact-resume
    test, which trains in-process and in a subprocess, then differed in the last bits)."""
    import torch

    from timid.devices import torch_threads

    make_dataset(tmp_path, episodes=1)
    with torch_threads(3):
        summary = extract_dataset("unit", CONFIG, root=tmp_path, progress=False, threads=1)
        assert summary["extracted"] and torch.get_num_threads() == 3
