"""`generate_dataset` and `timid generate`: layout, determinism, resume, committed manifests, bad input."""

import itertools
import json
import re
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import psutil
import pytest

from timid import paths
from timid.errors import TimidError
from timid.io import read_json
from timid.manifest import SPLITS, load_manifest, verify_checksums
from timid.profiles import get_profile
from timid.sim import generate as gen
from timid.sim.committed import rebuild, write_committed
from timid.sim.episodes import plan_jobs
from timid.sim.plans import MIN_MISTAKE_SECONDS
from timid.sim.record import read_video, write_video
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


def test_mistakes_are_shown_long_enough_and_pairs_share_their_content(built):
    root, manifest = built
    for ep in manifest.select():
        frames = np.load(paths.labels_path("tiny", ep.id, root)).sum()
        assert (frames == 0) if ep.label == 0 else (frames >= MIN_MISTAKE_SECONDS * ep.fps)
    for normal in [ep for ep in manifest.episodes if ep.label == 0]:
        twin = next(ep for ep in manifest.episodes if ep.task == normal.task and ep.domain == normal.domain
                    and ep.layout == normal.layout and ep.plan == normal.plan + 1)
        plans = [read_json(paths.trace_path("tiny", ep.id, root))["plan"] for ep in (normal, twin)]
        assert plans[0]["seconds"] == plans[1]["seconds"] and plans[0]["roles"] == plans[1]["roles"]
        visits = [[sorted(a["place"] for a in robot if a["kind"] == "goto") for robot in plan["actions"]]
                  for plan in plans]
        assert visits[0] == visits[1] and plans[0]["actions"] != plans[1]["actions"]
        assert normal.n_frames == twin.n_frames


def test_same_seed_is_byte_identical_with_parallel_workers(built, tmp_path, capfd):
    _, manifest = built
    capfd.readouterr()
    again = gen.generate_dataset(SMALL, root=tmp_path, seed=3, workers=2, progress=False)
    assert again.files == manifest.files
    assert capfd.readouterr() == ("", "")  # nothing printed, by the workers either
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
    with pytest.raises(TimidError, match="another config, seed or generator code; rerun with --force"):
        gen.generate_dataset(SMALL, root=root, seed=99, workers=1, progress=False)
    assert verify_checksums(manifest, root) == []


def test_data_made_by_other_code_is_refused_or_regenerated_with_force(built, tmp_path, monkeypatch):
    _, reference = built
    base = paths.dataset_dir("tiny", tmp_path)
    monkeypatch.setattr(gen, "source_digest", lambda: "older-code")
    old = gen.generate_dataset(replace(SMALL, dataset=replace(SMALL.dataset, shifted_per_task=0)),
                               root=tmp_path, seed=3, workers=1, progress=False)
    monkeypatch.undo()
    with pytest.raises(TimidError, match="rerun with --force"):
        gen.generate_dataset(SMALL, root=tmp_path, seed=3, workers=1, progress=False)
    assert load_manifest("tiny", tmp_path).to_json() == old.to_json()  # nothing touched
    fresh = gen.generate_dataset(SMALL, root=tmp_path, seed=3, workers=1, progress=False, force=True)
    assert fresh.files == reference.files
    traces = {read_json(f)["generation_key"] for f in (base / "traces").glob("*.json")}
    assert traces == {gen.generation_key(SMALL.dataset, 3)}


def test_generation_key_covers_the_generator_source(monkeypatch):
    key = gen.generation_key(SMALL.dataset, 3)
    monkeypatch.setattr(gen, "source_digest", lambda: "edited")
    assert gen.generation_key(SMALL.dataset, 3) != key


def test_source_digest_follows_every_file_of_sim_the_language_and_the_tasks(tmp_path, monkeypatch):
    fake = tmp_path / "repo"
    for rel in ("timid/ltl.py", "timid/specs.py", "timid/sim/a.py", "timid/sim/b.py"):
        (fake / rel).parent.mkdir(parents=True, exist_ok=True)
        (fake / rel).write_text(rel)
    monkeypatch.setattr(paths, "REPO_ROOT", fake)
    before = gen.source_digest()
    for rel in ("timid/ltl.py", "timid/specs.py", "timid/sim/b.py"):
        (fake / rel).write_text("changed")
        assert gen.source_digest() != before
        before = gen.source_digest()
    (fake / "timid/sim/c.py").write_text("new module")
    assert gen.source_digest() != before


def test_a_committed_manifest_rebuilds_and_verifies_checksums(built, tmp_path):
    root, manifest = built
    committed = write_committed(manifest, tmp_path / "small.json")
    rebuilt = rebuild(str(committed), root=tmp_path / "again", workers=1, progress=False)
    assert rebuilt.files == manifest.files
    data = json.loads(committed.read_text())
    data["files"]["labels/mutex_l0_p01.npy"] = "0" * 64
    committed.write_text(json.dumps(data))
    with pytest.raises(TimidError, match="differ: labels/mutex_l0_p01.npy"):
        rebuild(str(committed), root=tmp_path / "again", workers=1, progress=False)


def test_non_writable_output_folder_is_a_clear_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    with pytest.raises(TimidError, match="file: the data root is not a folder"):
        gen.generate_dataset(SMALL, root=blocker, seed=0, workers=1, progress=False)
    dataset = tmp_path / SMALL.name
    dataset.write_text("not a folder either")
    with pytest.raises(TimidError, match="cannot write the dataset here"):
        gen.generate_dataset(SMALL, root=tmp_path, seed=0, workers=1, progress=False)
    assert blocker.read_text() == "not a folder" and dataset.read_text() == "not a folder either"


@pytest.mark.parametrize("change,match", [
    (dict(robots=0), r"dataset.robots: must be between 2 .* got 0"),
    (dict(robots=7), r"dataset.robots: .* and 6 \(depot slots and colours\), got 7"),
    (dict(tasks=("mutex", "juggling")), "unknown task 'juggling'"),
    (dict(tasks=()), "dataset.tasks: no task"),
    (dict(layouts=5), "dataset.layouts: must be between 1 and 3"),
    (dict(plans_per_layout_task=2), "at least 3 executions per class"),
    (dict(plans_per_layout_task=(6, 6, 6)), "gives 3 counts for 2 tasks"),
    (dict(views=("top", "fisheye")), "dataset.views: unknown view 'fisheye'"),
    (dict(views=()), "dataset.views: no view given"),
    (dict(test_fraction=1.5), r"dataset.test_fraction: must be in \(0, 1\), got 1.5"),
    (dict(val_fraction=0.0), r"dataset.val_fraction: must be in \(0, 1\)"),
    (dict(fps=0), "dataset.fps: must be a whole number >= 1, got 0"),
    (dict(image_size=0), "dataset.image_size: must be a whole number >= 1, got 0"),
    (dict(episode_seconds=-3.0), "dataset.episode_seconds: must be > 0"),
    (dict(length_jitter=1.0), r"dataset.length_jitter: must be in \[0, 1\)"),
    (dict(shifted_per_task=-1), "dataset.shifted_per_task"),
])
def test_bad_configs_fail_before_anything_is_written(tmp_path, change, match):
    profile = replace(SMALL, dataset=replace(SMALL.dataset, **change))
    with pytest.raises(TimidError, match=match) as error:
        gen.generate_dataset(profile, root=tmp_path, seed=0, workers=1, progress=False)
    assert "\n" not in str(error.value)
    assert not (tmp_path / "tiny").exists()


def test_a_formula_over_an_unknown_proposition_is_refused(tmp_path, monkeypatch):
    from timid import specs

    typo = specs.Task(name="typo", formula="!lion U ball", mistake_formula="lion & !O bal",
                      prompt="", mistake_prompt="")
    monkeypatch.setitem(specs.TASKS, "typo", typo)
    profile = replace(SMALL, dataset=replace(SMALL.dataset, tasks=("typo",)))
    with pytest.raises(TimidError, match="task typo: mistake formula 'lion & !O bal' uses unknown "
                                         "proposition 'bal' \\(known: ball, lion\\)"):
        gen.generate_dataset(profile, root=tmp_path, seed=0, workers=1, progress=False)
    assert not (tmp_path / "tiny").exists()


def test_generation_prints_nothing_to_stdout(tmp_path, capfd):
    tiny = replace(SMALL, dataset=replace(SMALL.dataset, tasks=("ordering",), shifted_per_task=0))
    gen.generate_dataset(tiny, root=tmp_path, seed=1, workers=1, progress=False)
    assert capfd.readouterr().out == ""


def test_a_video_that_does_not_read_back_whole_is_never_committed(tmp_path):
    good = np.zeros((5, 32, 32, 3), np.uint8)
    write_video(tmp_path / "ok.mp4", good, fps=5)
    assert read_video(tmp_path / "ok.mp4").shape == (5, 32, 32, 3)
    frames = list(good) + [np.zeros((16, 16, 3), np.uint8)]  # the writer drops a frame of another size
    with pytest.raises(OSError, match="holds 5 frames, expected 6"):
        write_video(tmp_path / "bad.mp4", frames, fps=5)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ok.mp4"]


def test_killing_generate_stops_its_workers(tmp_path):
    timid = Path(sys.executable).with_name("timid")
    process = subprocess.Popen([str(timid), "generate", "--profile", "tiny", "--data-root", str(tmp_path),
                                "--workers", "2", "--no-progress"], stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)
    parent = psutil.Process(process.pid)
    deadline = time.monotonic() + 120
    workers = []
    while time.monotonic() < deadline and not list((tmp_path / "tiny").rglob("*.mp4")):
        workers = [c for c in parent.children(recursive=True) if c.is_running()] or workers
        time.sleep(0.2)
    workers = parent.children(recursive=True) or workers
    assert workers, "no worker processes seen"
    process.send_signal(signal.SIGTERM)
    process.wait(timeout=30)
    gone, alive = psutil.wait_procs(workers, timeout=15)
    assert not alive, [p.pid for p in alive]
    assert not list(tmp_path.rglob("*.part*"))
def test_cli_unknown_profile_is_one_line_error():
    timid = Path(sys.executable).with_name("timid")
    result = subprocess.run([str(timid), "generate", "--profile", "nope"], capture_output=True, text=True)
    assert result.returncode == 2
    assert "unknown profile 'nope'" in result.stderr and "Traceback" not in result.stderr


def test_cli_missing_committed_manifest_is_one_line_error(tmp_path):
    timid = Path(sys.executable).with_name("timid")
    result = subprocess.run([str(timid), "generate", "--manifest", str(tmp_path / "none")],
                            capture_output=True, text=True)
    assert result.returncode == 2 and "no such committed manifest" in result.stderr


def test_committed_manifests_exist_for_every_profile():
    folder = paths.REPO_ROOT / "data_manifests"
    for name in ("tiny", "default", "paper"):
        data = json.loads((folder / f"{name}.json").read_text())
        assert data["config"]["profile"] == name
        assert data["config"]["dataset"] == json.loads(json.dumps(
            __import__("dataclasses").asdict(get_profile(name).dataset)))
        assert data["code_version"] == gen.code_version(), f"{name}.json was made by other generator code"
        # tiny and default are committed with their checksums (built here); paper as a config only
        assert bool(data["files"]) == (name != "paper")


def test_the_default_committed_manifest_lists_every_planned_episode_and_file():
    """The committed default checksums cover exactly what its config plans (every episode,
    its labels, trace and one video per view), with the episode facts the planner gives."""
    data = json.loads((paths.REPO_ROOT / "data_manifests" / "default.json").read_text())
    config = get_profile("default").dataset
    jobs = plan_jobs(config, data["seed"])
    episodes = {e["id"]: e for e in data["episodes"]}
    assert list(episodes) == [job.id for job in jobs]
    for job in jobs:
        facts = episodes[job.id]
        assert (facts["task"], facts["label"], facts["split"], facts["domain"], facts["seed"]) == (
            job.task, job.label, job.split, job.domain, job.seed)
    expected = {f"labels/{e}.npy" for e in episodes} | {f"traces/{e}.json" for e in episodes} | {
        f"videos/{e}__{view}.mp4" for e, facts in episodes.items() for view in facts["views"]}
    assert set(data["files"]) == expected
    assert len([f for f in expected if f.startswith("videos/")]) == 516  # 156 x 3 views, 48 shifted
    assert all(re.fullmatch(r"[0-9a-f]{64}", digest) for digest in data["files"].values())


def test_cli_generate_takes_force():
    from timid.cli import build_parser

    assert build_parser().parse_args(["generate", "--force"]).force
    assert not build_parser().parse_args(["generate"]).force


def test_the_two_episodes_of_a_pair_share_one_search_and_take_one_class_each():
    config = SMALL.dataset
    normal, mistake = plan_jobs(config, seed=3)[:2]
    assert (normal.seed, normal.label, mistake.label) == (mistake.seed, 0, 1)
    gen.pair_executions.cache_clear()
    _, _, normal_trace, tried = gen.simulate(normal, config)
    _, _, mistake_trace, tried_again = gen.simulate(mistake, config)
    assert gen.pair_executions.cache_info().hits == 1 and tried == tried_again
    task = get_task(normal.task)
    assert task.satisfied(normal_trace) and not task.satisfied(mistake_trace)
    # the pool hands each worker the two adjacent jobs of a pair together
    assert gen.CHUNK == 2 and all(a.seed == b.seed for a, b in zip(*[iter(plan_jobs(config, 3))] * 2))


def test_exclusive_pair_whose_first_contents_cannot_show_two_robots_at_the_lion_is_found():
    """The default six-task profile's exclusive pair of seed 2336024904 in layout 1: 34 of its first
    40 contents give lion visits to one robot only and are never run, and the 6 run give no normal
    execution; counting only the contents run, the search goes on and finds both classes."""
    found, _ = gen.pair_executions("exclusive", 1, 2336024904, get_profile("default").dataset)
    (normal, _, normal_trace), (mistake, _, mistake_trace) = found[0], found[1]
    task = get_task("exclusive")
    assert normal.content == mistake.content
    assert task.satisfied(normal_trace) and not task.satisfied(mistake_trace)


@pytest.mark.parametrize("shows,run,drawn", [
    ([False, True], gen.MAX_CONTENTS, 2 * gen.MAX_CONTENTS),  # only the contents run count
    ([False], 0, gen.MAX_DRAWS),  # contents that can never show: drawn MAX_DRAWS times
])
def test_the_search_of_a_pair_gives_up_after_max_contents_run_or_max_draws(monkeypatch, shows, run, drawn):
    cycle = itertools.cycle(shows)
    monkeypatch.setattr(gen, "can_show", lambda content, names: next(cycle))
    monkeypatch.setattr(gen, "_execute", lambda *args: (None, None, False))  # never complete
    with pytest.raises(TimidError, match=rf"\({run} contents run of {drawn} drawn\)"):
        gen.pair_executions.__wrapped__("exclusive", 1, 7, get_profile("default").dataset)
