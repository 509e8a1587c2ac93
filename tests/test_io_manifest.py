"""Atomic writes leave no partial file; the manifest round-trips and checks its checksums."""

import numpy as np
import pytest

from timid.io import atomic_path, atomic_save_npy, atomic_write_json, read_json, sha256_file
from timid.manifest import Episode, Manifest, load_manifest, save_manifest, verify_checksums


def test_failed_atomic_write_keeps_the_old_file_and_leaves_no_partial(tmp_path):
    target = tmp_path / "labels.npy"
    atomic_save_npy(target, np.arange(3))
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_bytes(b"half")
            raise RuntimeError("killed")
    assert np.load(target).tolist() == [0, 1, 2]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["labels.npy"]


def test_read_json_names_the_file_when_malformed(tmp_path):
    bad = tmp_path / "manifest.json"
    bad.write_text("{not json")
    with pytest.raises(ValueError, match="manifest.json: not valid JSON"):
        read_json(bad)


def episode(**changes):
    fields = dict(id="mutex_l0_p00", task="mutex", layout=0, domain="sim", label=1, split="train",
                  n_frames=64, fps=8, views=("top", "side_a"))
    return Episode(**(fields | changes))


def test_manifest_round_trip_selection_and_checksums(tmp_path):
    video = tmp_path / "tiny" / "videos" / "mutex_l0_p00__top.mp4"
    video.parent.mkdir(parents=True)
    video.write_bytes(b"frames")
    manifest = Manifest(name="tiny", config={"fps": 8}, seed=3,
                        episodes=[episode(), episode(id="mutex_shifted_p00", domain="shifted", split="test")],
                        files={"videos/mutex_l0_p00__top.mp4": sha256_file(video)})
    save_manifest(manifest, tmp_path)
    loaded = load_manifest("tiny", tmp_path)
    assert loaded == manifest
    assert [e.id for e in loaded.select(domain="shifted")] == ["mutex_shifted_p00"]
    assert loaded.episodes[0].video_keys() == ["mutex_l0_p00__top", "mutex_l0_p00__side_a"]
    assert verify_checksums(loaded, tmp_path) == []
    video.write_bytes(b"tampered")
    assert verify_checksums(loaded, tmp_path) == ["videos/mutex_l0_p00__top.mp4"]


def test_bad_episode_fields_and_missing_manifest_are_named(tmp_path):
    with pytest.raises(ValueError, match="mutex_l0_p00: split 'dev'"):
        episode(split="dev")
    with pytest.raises(FileNotFoundError, match="nothing/manifest.json: no manifest"):
        load_manifest("nothing", tmp_path)
    atomic_write_json(tmp_path / "broken" / "manifest.json", {"name": "broken"})
    with pytest.raises(ValueError, match="broken/manifest.json: malformed manifest"):
        load_manifest("broken", tmp_path)
