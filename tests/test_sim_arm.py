"""The arm domain: labels from contacts, pixels agreeing with the simulated state, the dataset contract."""

from __future__ import annotations

import os
from dataclasses import replace

import numpy as np
import pytest

from timid import paths
from timid.checks import verify_dataset
from timid.errors import TimidError
from timid.io import read_json
from timid.manifest import load_manifest
from timid.profiles import PROFILES, get_profile
from timid.sim.arm import episode as arm_episode
from timid.sim.arm.cameras import ARM_VIEWS, arm_renderer
from timid.sim.arm.config import check_config
from timid.sim.arm.generate import generate_arm_dataset, generation_key, run_episode
from timid.sim.arm.jobs import plan_arm_jobs
from timid.sim.arm.labels import GRASP
from timid.sim.arm.probe import food_mask, frame_statistics, probe_auc
from timid.sim.arm.scene import ArmScene, Placement, look
from timid.sim.arm.script import MISTAKES, Mistake
from timid.sim.config import ArmConfig
from timid.sim.record import read_video

# 3 clean and 4 mistake episodes (one of each kind), small and quick
CONFIG = ArmConfig(episodes=7, mistake_share=0.57, image_size=80, fps=8, speed=(1.6, 1.9), workers=1)
PLACEMENT = Placement(food=(0.05, -0.15), bowl=(0.05, 0.16), cup=(0.21, 0.0))
NAME = "tiny-arm"
PROFILE = replace(get_profile("tiny"), arm=CONFIG)


def _execute(mistake):
    d = arm_episode.Draw(PLACEMENT, (0.4, -0.6, 1.0), 0.6, 0.45, 1.0, mistake)
    with ArmScene(PLACEMENT, look(d.light, d.ambient, d.diffuse)) as scene:
        phases, trace, states, injection = arm_episode._execute(scene, d, 8)
    return GRASP.frame_labels(trace), trace, injection


@pytest.mark.parametrize("kind", [None, *MISTAKES])
def test_planted_mistake_labels_frames_after_its_injection_only(kind):
    labels, trace, injection = _execute(Mistake(kind, 0.4) if kind else None)
    if kind is None:
        assert not labels.any()
        assert any("held" in frame for frame in trace)  # the clean grasp really holds the food
        return
    first = int(np.argmax(labels))  # frame i shows the scene at the end of its step, (i + 1) / fps
    assert labels.any() and (first + 1) / 8 >= injection, (kind, first, injection)
    assert not any("held" in frame for frame in trace[first:first + 3])


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    root = tmp_path_factory.mktemp("arm")
    manifest = generate_arm_dataset(PROFILE, root=root, seed=3, progress=False)
    return root, manifest


def test_dataset_follows_the_manifest_contract(built):
    root, manifest = built
    assert load_manifest(NAME, root).to_json() == manifest.to_json()
    assert verify_dataset(manifest, root) == []
    assert {ep.task for ep in manifest.episodes} == {"grasp"}
    for split in ("train", "val", "test"):
        assert {ep.label for ep in manifest.select(split=split)} == {0, 1}
    kinds = set()
    for ep in manifest.episodes:
        labels = np.load(paths.labels_path(NAME, ep.id, root))
        trace = read_json(paths.trace_path(NAME, ep.id, root))
        assert labels.dtype == np.uint8 and len(labels) == ep.n_frames == trace["n_frames"]
        assert int(labels.any()) == ep.label
        assert np.array_equal(labels, GRASP.frame_labels(trace["propositions"]))
        kinds.add(trace["mistake"])
    assert kinds == {None, *MISTAKES}


def test_food_is_drawn_where_the_simulation_says(built):
    """In labelled frames, the food's orange pixels sit at its simulated position projected into each view."""
    root, manifest = built
    seen = checked = 0
    for ep in manifest.episodes:
        labels = np.load(paths.labels_path(NAME, ep.id, root))
        trace = read_json(paths.trace_path(NAME, ep.id, root))
        states = np.asarray(trace["states"])
        frames = [i for i, p in enumerate(trace["propositions"]) if labels[i] or "held" in p]
        with ArmScene(Placement(**trace["placement"]), look(trace["light"], 0.6, 0.4)) as scene:
            renderer = arm_renderer(scene, CONFIG.image_size)
            for view in ep.views:
                video = read_video(paths.video_path(NAME, ep.id, view, root))
                for i in frames[::3]:
                    checked += 1
                    ys, xs = np.nonzero(food_mask(video[i]))
                    if len(xs) < 3:  # the hand may hide the food in one view
                        continue
                    seen += 1
                    column, row = renderer.project(view, states[i, 9:12])[0]
                    assert np.hypot(xs.mean() - column, ys.mean() - row) < 4, (ep.id, view, i)
    assert checked > 20 and seen > 0.6 * checked


def test_same_seed_gives_byte_identical_files(built, tmp_path):
    root, manifest = built
    key = generation_key(CONFIG, 3)
    jobs = plan_arm_jobs(CONFIG, 3)
    for job in (jobs[0], jobs[-1]):
        run_episode(job, CONFIG, NAME, str(tmp_path), key)
        for rel in [f"labels/{job.id}.npy", f"traces/{job.id}.json"] + [
                f"videos/{job.id}__{view}.mp4" for view in CONFIG.views]:
            a, b = paths.dataset_dir(NAME, root) / rel, paths.dataset_dir(NAME, tmp_path) / rel
            assert a.read_bytes() == b.read_bytes(), rel


def test_rerun_redoes_only_unfinished_episodes_and_refuses_another_generation_key(built):
    root, manifest = built
    base = paths.dataset_dir(NAME, root)
    victim = manifest.episodes[2].id
    os.remove(paths.trace_path(NAME, victim, root))
    others = {p: p.stat().st_mtime_ns for p in (base / "videos").iterdir() if not p.name.startswith(victim)}
    again = generate_arm_dataset(PROFILE, root=root, seed=3, progress=False)
    assert again.files == manifest.files
    assert all(p.stat().st_mtime_ns == mtime for p, mtime in others.items())
    with pytest.raises(TimidError, match="--force"):
        generate_arm_dataset(PROFILE, root=root, seed=4, progress=False)


@pytest.mark.parametrize("field, value, message", [
    ("fps", 7, "arm.fps: must divide the 240 Hz physics"),
    ("episodes", 4, "arm.episodes: must be a whole number >= 6"),
    ("views", ("top",), "arm.views: must name distinct views"),
    ("mistakes", ("drop",), "arm.mistakes: must name kinds"),
    ("speed", (2.0, 1.0), "arm.speed"),
])
def test_bad_config_is_one_line_naming_the_field(field, value, message):
    with pytest.raises(TimidError) as err:
        check_config(ArmConfig(**{field: value}))
    assert str(err.value).startswith(message) and "\n" not in str(err.value)


def test_every_profile_has_a_valid_arm_section_whose_defaults_name_the_arm_package():
    assert ArmConfig().mistakes == MISTAKES and ArmConfig().views == ARM_VIEWS
    for name in PROFILES:
        check_config(get_profile(name).arm)


def test_cli_generates_arm_data_under_its_own_name_and_refuses_a_foreign_generation_key(built, capsys):
    from timid.cli import main

    root, _ = built  # holds tiny-arm made by the tests' config, not the tiny profile's
    assert main(["generate", "--profile", "tiny", "--domain", "arm", "--data-root", str(root),
                 "--no-progress"]) == 2
    assert main(["generate", "--domain", "arm", "--manifest", "data_manifests/tiny.json"]) == 2
    errors = capsys.readouterr().err.splitlines()
    assert len(errors) == 2
    assert errors[0].startswith(f"timid generate: error: {paths.dataset_dir(NAME, root)}: ") and "--force" in errors[0]
    assert errors[1].startswith("timid generate: error: --manifest:")


def test_frame_probe_reads_the_food_and_scores_the_test_frames(built):
    root, manifest = built
    frames = np.zeros((2, 10, 10, 3), np.uint8)
    frames[1, 2:4, 6:8] = (230, 100, 10)  # a 2 x 2 patch of food orange
    stats = frame_statistics(frames)
    assert stats[0, :3].tolist() == [0, -1, -1]
    assert stats[1, :3] == pytest.approx([0.04, 0.25, 0.65])
    assert 0 <= probe_auc(manifest, root) <= 1


def test_grasp_is_the_task_librarys_and_reads_only_the_arms_propositions():
    from timid import tasksets
    from timid.sim.arm import labels
    from timid.specs import TASKS, check_propositions, get_task

    assert labels.GRASP is get_task("grasp") is TASKS["grasp"]
    check_propositions(labels.GRASP, labels.PROPOSITIONS)  # no unknown proposition
    assert tasksets.parse("grasp").single == "grasp"  # `--task grasp` on the arm's dataset
    trace = [{"due"}, {"due", "held", "grip", "lifted"}, {"due"}, set()]
    assert labels.GRASP.frame_labels(trace).tolist() == [1, 0, 1, 0]
    assert not labels.GRASP.satisfied(trace) and labels.GRASP.satisfied([set(), {"due", "held"}])


def test_arm_data_go_stale_when_what_they_build_on_changes(monkeypatch):
    from timid.sim.arm import generate as arm_generate

    seen = []
    monkeypatch.setattr(arm_generate, "digest_sources", lambda files: seen.extend(files) or "d")
    arm_generate.source_digest()
    names = {f.relative_to(paths.REPO_ROOT).as_posix() for f in seen}
    assert {"timid/ltl.py", "timid/specs.py", "timid/sim/record.py",
            "timid/sim/episodes.py", "timid/sim/arm/scene.py", "timid/sim/arm/labels.py"} <= names
    # where and whether episodes are made, not what they hold (timid.sim.driver.NOT_CONTENT)
    assert not {"timid/sim/driver.py", "timid/sim/committed.py", "timid/sim/probe.py"} & names


def test_grasp_trains_and_tests_on_the_arms_dataset_through_the_same_pipeline(built, tmp_path):
    """Downstream unchanged: features, prompts and TIMID's training read the arm's dataset."""
    from timid.cli import main

    root, _ = built
    common = ["--profile", "tiny", "--data-root", str(root)]
    assert main(["extract", "--dataset", NAME, "--no-progress", *common]) == 0
    out = tmp_path / "run"
    assert main(["train", "--dataset", NAME, "--task", "grasp", "--out", str(out), *common]) == 0
    metrics = read_json(out / "metrics.json")
    assert metrics["task"] == "grasp" and metrics["dataset"] == NAME
    sim = metrics["test"]["sim"]
    assert sim["videos"] > 0 and sim["positive_segments"] > 0 and 0 <= sim["roc_auc"] <= 1


def test_arm_moments_are_the_middle_of_the_grasp_and_of_the_mistake_or_the_carry():
    from timid.viz.dataset import arm_moments

    phases = ["approach"] * 3 + ["close"] * 4 + ["lift"] * 2 + ["carry"] * 6
    due = [[]] * 9 + [["due"]] * 6
    trace = {"phases": phases, "propositions": due}
    assert arm_moments(trace, np.zeros(15, dtype=np.uint8)) == [5, 12]  # close 3-6, due 9-14
    labels = np.zeros(15, dtype=np.uint8)
    labels[12:15] = 1
    assert arm_moments(trace, labels) == [5, 13]  # mistake frames 12-14


def test_arm_frame_grid_shows_every_view_at_both_moments_with_label_and_contact_state(built):
    import matplotlib

    matplotlib.use("Agg")
    from timid.viz.dataset import arm_frame_grid

    root, manifest = built
    picks = [next(ep for ep in manifest.episodes if ep.label == label) for label in (0, 1)]
    fig = arm_frame_grid(manifest, picks, root=root)
    titles = [ax.get_title() for ax in fig.axes if ax.images]
    assert len(titles) == 2 * 2 * len(CONFIG.views)
    normal, mistake = titles[:6], titles[6:]
    assert all("(normal)" in t and "MISTAKE" not in t for t in normal)
    assert any("held" in t for t in normal[3:])  # the clean carry holds the food
    assert all("(mistake: " in t for t in mistake) and all("MISTAKE" in t for t in mistake[3:])
    assert {t.split("), ")[1].split("\n")[0] for t in titles} == set(CONFIG.views)
