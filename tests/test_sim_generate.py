"""`generate_dataset` and `timid generate`: layout on disk, determinism, resume, recipes, bad input."""

import json
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest

from timid import paths
from timid.errors import TimidError
from timid.io import read_json
from timid.manifest import SPLITS, load_manifest, verify_checksums
from timid.profiles import get_profile
from timid.sim import generate as gen
from timid.sim.recipes import rebuild, write_recipe
from timid.specs import get_task

SMALL = replace(get_profile("tiny"), dataset=replace(get_profile("tiny").dataset, image_size=48, fps=5))


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    root = tmp_path_factory.mktemp("data")
    return root, gen.generate_dataset(SMALL, root=root, seed=3, workers=1, progress=False)


def test_layout_on_disk_and_manifest(built):
    root, manifest = built
    base = paths.dataset_dir("tiny", root)
    assert load_manifest("tiny", root).to_json() == manifest.to_json()
    assert verify_checksums(manifest, root) == []
    assert manifest.seed == 3 and manifest.code_version.startswith("0.1.0+sim.")
    assert manifest.config["dataset"]["image_size"] == 48
    for ep in manifest.episodes:
        assert ep.views == (("top", "side_a", "side_b") if ep.domain == "sim" else ("corner",))
        labels = np.load(paths.labels_path("tiny", ep.id, root))
        assert labels.dtype == np.uint8 and labels.shape == (ep.n_frames,)
        trace = read_json(paths.trace_path("tiny", ep.id, root))
        assert len(trace["propositions"]) == ep.n_frames
        # labels come from the simulated positions, through the task formula
        assert (get_task(ep.task).frame_labels(trace["propositions"]) == labels).all()
        assert int(labels.any()) == ep.label == int(not get_task(ep.task).satisfied(trace["propositions"]))
        for view in ep.views:
            rel = paths.video_path("tiny", ep.id, view, root).relative_to(base).as_posix()
            assert rel in manifest.files
    assert not list(base.rglob("*.part"))


def test_every_video_decodes_to_exactly_n_frames(built):
    root, manifest = built
    for ep in manifest.episodes[::3]:
        for view in ep.views:
            capture = cv2.VideoCapture(str(paths.video_path("tiny", ep.id, view, root)))
            count = 0
            while capture.read()[0]:
                count += 1
            assert count == ep.n_frames, (ep.id, view)


def test_ids_splits_and_class_balance(built):
    _, manifest = built
    for task in ("mutex", "ordering"):
        for split in SPLITS:
            labels = {ep.label for ep in manifest.select(task=task, split=split, domain="sim")}
            assert labels == {0, 1}, (task, split)
        shifted = manifest.select(task=task, domain="shifted")
        assert {ep.split for ep in shifted} == {"test"} and {ep.label for ep in shifted} == {0, 1}
        assert shifted[0].id == f"{task}_shifted_p00"
    assert manifest.episodes[0].id == "mutex_l0_p00"


def test_mistakes_cover_a_good_share_of_frames(built):
    root, manifest = built
    for ep in manifest.select():
        share = np.load(paths.labels_path("tiny", ep.id, root)).mean()
        assert (share == 0) if ep.label == 0 else (0.12 <= share <= 0.45)


def test_same_seed_is_byte_identical_with_parallel_workers(built, tmp_path):
    _, manifest = built
    again = gen.generate_dataset(SMALL, root=tmp_path, seed=3, workers=2, progress=False)
    assert again.files == manifest.files
    other = gen.generate_dataset(replace(SMALL, dataset=replace(SMALL.dataset, shifted_per_task=0)),
                                 root=tmp_path / "other", seed=4, workers=1, progress=False)
    differing = [k for k in other.files if k.startswith("labels/") and other.files[k] != manifest.files[k]]
    assert differing


def test_resume_after_a_crash_redoes_only_unfinished_episodes(built, tmp_path, monkeypatch):
    _, reference = built
    calls = []
    real_write = gen.write_video

    def crash_on_third_video(path, frames, fps):
        calls.append(path)
        if len(calls) == 3:
            raise KeyboardInterrupt("killed")
        real_write(path, frames, fps)

    monkeypatch.setattr(gen, "write_video", crash_on_third_video)
    with pytest.raises(KeyboardInterrupt):
        gen.generate_dataset(SMALL, root=tmp_path, seed=3, workers=1, progress=False)
    base = paths.dataset_dir("tiny", tmp_path)
    assert not (base / "manifest.json").exists()
    assert not list((base / "traces").glob("*.json")) if (base / "traces").exists() else True
    assert not list(base.rglob("*.part*"))
    monkeypatch.setattr(gen, "write_video", real_write)
    simulated = []
    real_simulate = gen.simulate
    monkeypatch.setattr(gen, "simulate", lambda job, config: simulated.append(job.id) or real_simulate(job, config))
    finished = gen.generate_dataset(SMALL, root=tmp_path, seed=3, workers=1, progress=False)
    assert finished.files == reference.files
    assert len(simulated) == len(reference.episodes)  # nothing was finished before the crash
    simulated.clear()
    (base / "traces" / "ordering_l0_p02.json").unlink()
    assert gen.generate_dataset(SMALL, root=tmp_path, seed=3, workers=1, progress=False).files == reference.files
    assert simulated == ["ordering_l0_p02"]


def test_rerun_with_another_seed_into_the_same_folder_is_refused(built):
    root, manifest = built
    with pytest.raises(TimidError, match="another config or seed"):
        gen.generate_dataset(SMALL, root=root, seed=99, workers=1, progress=False)
    assert verify_checksums(manifest, root) == []


def test_recipe_rebuild_verifies_checksums(built, tmp_path):
    root, manifest = built
    recipe = write_recipe(manifest, tmp_path / "small.json")
    rebuilt = rebuild(str(recipe), root=tmp_path / "again", workers=1, progress=False)
    assert rebuilt.files == manifest.files
    data = json.loads(recipe.read_text())
    data["files"]["labels/mutex_l0_p01.npy"] = "0" * 64
    recipe.write_text(json.dumps(data))
    with pytest.raises(TimidError, match="differ: labels/mutex_l0_p01.npy"):
        rebuild(str(recipe), root=tmp_path / "again", workers=1, progress=False)


def test_non_writable_output_folder_is_a_clear_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    with pytest.raises(TimidError, match="cannot write the dataset here"):
        gen.generate_dataset(SMALL, root=blocker, seed=0, workers=1, progress=False)
    assert blocker.read_text() == "not a folder"


@pytest.mark.parametrize("change,match", [
    (dict(robots=0), "robots must be at least 1"),
    (dict(tasks=("mutex", "juggling")), "unknown task 'juggling'"),
    (dict(layouts=5), "between 1 and 3"),
    (dict(plans_per_layout_task=2), "at least 3 executions per class"),
])
def test_bad_configs_fail_before_anything_is_written(tmp_path, change, match):
    profile = replace(SMALL, dataset=replace(SMALL.dataset, **change))
    with pytest.raises(TimidError, match=match):
        gen.generate_dataset(profile, root=tmp_path, seed=0, workers=1, progress=False)
    assert not (tmp_path / "tiny").exists()


def test_cli_unknown_profile_is_one_line_error():
    timid = Path(sys.executable).with_name("timid")
    result = subprocess.run([str(timid), "generate", "--profile", "nope"], capture_output=True, text=True)
    assert result.returncode == 2
    assert "unknown profile 'nope'" in result.stderr and "Traceback" not in result.stderr


def test_cli_missing_recipe_is_one_line_error(tmp_path):
    timid = Path(sys.executable).with_name("timid")
    result = subprocess.run([str(timid), "generate", "--manifest", str(tmp_path / "none")],
                            capture_output=True, text=True)
    assert result.returncode == 2 and "no such recipe" in result.stderr


def test_committed_recipes_exist_for_every_profile():
    folder = paths.REPO_ROOT / "data_manifests"
    for name in ("tiny", "default", "paper"):
        data = json.loads((folder / f"{name}.json").read_text())
        assert data["config"]["profile"] == name
        assert data["config"]["dataset"] == json.loads(json.dumps(
            __import__("dataclasses").asdict(get_profile(name).dataset)))
        assert bool(data["files"]) == (name != "paper")
