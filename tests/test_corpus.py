"""The bad-input corpus: every failure a user can cause, through the `timid` command.

Each case builds its bad input in a fresh copy of a small generated-and-extracted
dataset with two trained checkpoints, runs one command in-process, and asserts
the exit code (2: bad input, 1: the environment failed), that the one-line error
names the file (or argument), that no traceback is printed, and that the md5 of
every file already on disk is unchanged. Full and read-only outputs use a small
real tmpfs where this machine may mount one, and an injected OS error otherwise.
"""

from __future__ import annotations

import errno
import hashlib
import os
import shutil
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from test_data import ENCODER, make_feature_tree

from timid import paths
from timid.cli import main
from timid.io import atomic_write_json, read_json

REAL_BACKBONE = "efficientnet_lite0"
COMMON = ["--profile", "tiny", "--prompt-encoder", ENCODER]


def md5_tree(*folders: Path) -> dict[str, str]:
    return {str(p): hashlib.md5(p.read_bytes()).hexdigest()
            for folder in folders for p in sorted(Path(folder).rglob("*")) if p.is_file()}


def write_mp4(path: Path, n_frames: int, width: int = 32, height: int = 32) -> Path:
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 8, (width, height))
    for i in range(n_frames):
        writer.write(np.full((height, width, 3), (7 * i) % 255, dtype=np.uint8))
    writer.release()
    return path


def real_backbone_metadata() -> dict:
    from timid.features.cache import backbone_for
    from timid.features.config import FeatureConfig

    return backbone_for(FeatureConfig(input_size=32, frames_per_segment=2)).metadata()


@pytest.fixture(scope="module")
def base(tmp_path_factory) -> Path:
    """``data/`` with dataset ``synth`` (fake backbone, D=16) and ``real`` (EfficientNet
    metadata, D=2560), ``runs/synth`` and ``runs/real`` trained one epoch, and ``videos/``."""
    root = tmp_path_factory.mktemp("corpus")
    data = root / "data"
    make_feature_tree(data, dim=16, text_dim=8)
    manifest = make_feature_tree(data, dataset="real", dim=2560, text_dim=8,
                                 backbone=REAL_BACKBONE, per_split={"train": 4, "val": 2, "test": 2})
    meta = real_backbone_metadata()
    for ep in manifest.episodes:
        json_path = paths.metadata_path(paths.feature_path("real", REAL_BACKBONE, ep.id, "top", data))
        atomic_write_json(json_path, read_json(json_path) | meta)
    for dataset, backbone in (("synth", "fakenet"), ("real", REAL_BACKBONE)):
        code = main(["train", "--dataset", dataset, "--task", "mutex", *COMMON, "--backbone",
                     backbone, "--epochs", "1", "--out", str(root / "runs" / dataset),
                     "--data-root", str(data)])
        assert code == 0
    videos = root / "videos"
    videos.mkdir()
    write_mp4(videos / "good.mp4", 40)
    return root


@pytest.fixture
def tree(base, tmp_path) -> Path:
    shutil.copytree(base, tmp_path / "t")
    return tmp_path / "t"


def synth_file(tree: Path, kind: str, split: str = "train") -> Path:
    """The features or labels of the first episode of a split of ``synth``."""
    episode = f"mutex-{split}-sim-00"
    if kind == "labels":
        return paths.labels_path("synth", episode, tree / "data")
    return paths.feature_path("synth", "fakenet", episode, "top", tree / "data")


def train_synth(tree: Path) -> list[str]:
    return ["train", "--dataset", "synth", "--task", "mutex", *COMMON, "--backbone", "fakenet",
            "--epochs", "1", "--out", str(tree / "runs" / "new"), "--data-root", str(tree / "data")]


def evaluate_synth(tree: Path, *extra: str) -> list[str]:
    return ["evaluate", "--ckpt", str(tree / "runs" / "synth" / "checkpoints" / "best.ckpt"),
            "--dataset", "synth", "--data-root", str(tree / "data"), *extra]


def predict(tree: Path, video: Path, *extra: str, ckpt: Path | None = None) -> list[str]:
    ckpt = ckpt or tree / "runs" / "real" / "checkpoints" / "best.ckpt"
    return ["predict", str(video), "--task", "mutex", "--ckpt", str(ckpt),
            "--out", str(tree / "out"), *extra]


# --- the cases: each returns (argv, the file or argument the message must name) ---------------

def video_empty(tree):
    (tree / "videos" / "empty.mp4").write_bytes(b"")
    return predict(tree, tree / "videos" / "empty.mp4"), tree / "videos" / "empty.mp4"


def video_truncated(tree):
    good = (tree / "videos" / "good.mp4").read_bytes()
    (tree / "videos" / "cut.mp4").write_bytes(good[: len(good) // 3])
    return predict(tree, tree / "videos" / "cut.mp4"), tree / "videos" / "cut.mp4"


def video_text(tree):
    (tree / "videos" / "notes.mp4").write_text("these are not frames\n")
    return predict(tree, tree / "videos" / "notes.mp4"), tree / "videos" / "notes.mp4"


def video_one_frame(tree):
    write_mp4(tree / "videos" / "one.mp4", 1)
    return predict(tree, tree / "videos" / "one.mp4"), tree / "videos" / "one.mp4"


def video_missing(tree):
    return predict(tree, tree / "videos" / "absent.mp4"), tree / "videos" / "absent.mp4"


def checkpoint_corrupt(tree):
    ckpt = tree / "junk.ckpt"
    ckpt.write_bytes(np.random.default_rng(0).integers(0, 256, 4096, dtype=np.uint8).tobytes())
    return predict(tree, tree / "videos" / "good.mp4", ckpt=ckpt), ckpt


def checkpoint_truncated(tree):
    ckpt = tree / "half.ckpt"
    whole = (tree / "runs" / "real" / "checkpoints" / "best.ckpt").read_bytes()
    ckpt.write_bytes(whole[: len(whole) // 2])
    return predict(tree, tree / "videos" / "good.mp4", ckpt=ckpt), ckpt


def checkpoint_foreign_tensors(tree):
    import torch

    ckpt = tree / "other.ckpt"
    torch.save({"state_dict": {"layer.weight": torch.zeros(3)}, "epoch": 4}, ckpt)
    return evaluate_synth(tree)[:2] + [str(ckpt)] + evaluate_synth(tree)[3:], ckpt


def checkpoint_foreign_objects(tree):
    import collections
    import pickle

    ckpt = tree / "pickled.ckpt"
    ckpt.write_bytes(pickle.dumps(collections.Counter("abc")))
    return predict(tree, tree / "videos" / "good.mp4", ckpt=ckpt), ckpt


def checkpoint_missing(tree):
    ckpt = tree / "none.ckpt"
    return predict(tree, tree / "videos" / "good.mp4", ckpt=ckpt), ckpt


def features_nan(tree):
    path = synth_file(tree, "features")
    array = np.load(path)
    array[2, 1] = np.nan
    np.save(path, array)
    return train_synth(tree), path


def features_wrong_dimension(tree):
    path = synth_file(tree, "features")
    np.save(path, np.load(path)[:, :12])
    return train_synth(tree), path


def features_wrong_segments(tree):
    path = synth_file(tree, "features", "test")
    np.save(path, np.load(path)[:-3])
    return evaluate_synth(tree), path


def features_missing(tree):
    path = synth_file(tree, "features", "val")
    path.unlink()
    return train_synth(tree), path


def features_text(tree):
    path = synth_file(tree, "features")
    path.write_text("1, 2, 3\n")
    return train_synth(tree), path


def labels_wrong_length(tree):
    path = synth_file(tree, "labels")
    labels = np.load(path)
    np.save(path, np.concatenate([labels, np.zeros(5, np.uint8)]))
    return train_synth(tree), path


def labels_not_binary(tree):
    path = synth_file(tree, "labels", "test")
    labels = np.load(path)
    labels[3] = 7
    np.save(path, labels)
    return evaluate_synth(tree), path


def manifest_not_json(tree):
    path = paths.manifest_path("synth", tree / "data")
    path.write_text('{"name": "synth", "episodes": [')
    return train_synth(tree), path


def manifest_malformed(tree):
    path = paths.manifest_path("synth", tree / "data")
    data = read_json(path)
    data["episodes"][0]["split"] = "holdout"
    atomic_write_json(path, data)
    return evaluate_synth(tree), path


def manifest_missing(tree):
    path = paths.manifest_path("synth", tree / "data")
    path.unlink()
    return train_synth(tree), path


def output_file_is_a_folder(tree):
    (tree / "metrics.json").mkdir()
    return evaluate_synth(tree, "--out", str(tree / "metrics.json")), tree / "metrics.json"


def output_folder_is_a_file(tree):
    (tree / "out").write_text("a file where the folder should be")
    return predict(tree, tree / "videos" / "good.mp4"), tree / "out"


def output_under_a_file(tree):
    (tree / "plain").write_text("x")
    return evaluate_synth(tree, "--out", str(tree / "plain" / "m.json")), tree / "plain"


CASES = {  # name: (case, exit code, words the message must hold besides the file)
    "video-empty": (video_empty, 2, "empty file"),
    "video-truncated": (video_truncated, 2, "video"),
    "video-text": (video_text, 2, "not a readable video"),
    "video-one-frame": (video_one_frame, 2, "shorter than one segment"),
    "video-missing": (video_missing, 2, "video not found"),
    "checkpoint-corrupt": (checkpoint_corrupt, 2, "checkpoint"),
    "checkpoint-truncated": (checkpoint_truncated, 2, "checkpoint"),
    "checkpoint-foreign-tensors": (checkpoint_foreign_tensors, 2, "checkpoint"),
    "checkpoint-foreign-objects": (checkpoint_foreign_objects, 2, "checkpoint"),
    "checkpoint-missing": (checkpoint_missing, 2, "checkpoint not found"),
    "features-nan": (features_nan, 2, "NaN"),
    "features-wrong-dimension": (features_wrong_dimension, 2, "dimension 12, expected 16"),
    "features-wrong-segments": (features_wrong_segments, 2, "segments"),
    "features-missing": (features_missing, 2, "features"),
    "features-text": (features_text, 2, "not a readable .npy array"),
    "labels-wrong-length": (labels_wrong_length, 2, "frame labels"),
    "labels-not-binary": (labels_not_binary, 2, "must be 0 or 1, found [7]"),
    "manifest-not-json": (manifest_not_json, 2, "not valid JSON"),
    "manifest-malformed": (manifest_malformed, 2, "split 'holdout'"),
    "manifest-missing": (manifest_missing, 2, "no manifest"),
    "output-file-is-a-folder": (output_file_is_a_folder, 2, "is a folder, expected a file"),
    "output-folder-is-a-file": (output_folder_is_a_file, 2, "is a file, expected a folder"),
    "output-under-a-file": (output_under_a_file, 2, "is a file, expected a folder"),
}


def run_case(argv: list[str], capsys) -> tuple[int, str]:
    try:
        code = main(argv)
    except SystemExit as exit_info:  # argparse
        code = exit_info.code
    return code, capsys.readouterr().err


@pytest.mark.parametrize("name", CASES)
def test_bad_input_is_a_one_line_error_naming_the_file_and_changes_nothing(name, tree, capsys):
    case, expected_code, words = CASES[name]
    argv, named = case(tree)
    before = md5_tree(tree)
    code, err = run_case(argv, capsys)
    lines = [line for line in err.splitlines() if line.startswith("timid ")]
    assert code == expected_code, err
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith(f"timid {argv[0]}: error: ") and str(named) in lines[0], lines[0]
    assert words in lines[0] and "weights_only" not in lines[0], lines[0]
    after = md5_tree(tree)
    assert {path: after.get(path) for path in before} == before


@pytest.mark.parametrize("argv, named", [
    (["train", "--task", "mutex", "--epochs", "0"], "--epochs"),
    (["train", "--task", "mutex", "--epochs", "-1"], "--epochs"),
    (["predict", "v.mp4", "--task", "mutex", "--ckpt", "c", "--threshold", "nan"], "--threshold"),
    (["predict", "v.mp4", "--task", "mutex", "--ckpt", "c", "--threshold", "-0.1"], "--threshold"),
    (["generate", "--workers", "0"], "--workers"),
    (["extract", "--devices", "-2"], "--devices"),
])
def test_bad_numbers_are_refused_before_anything_runs(argv, named, tree, capsys):
    before = md5_tree(tree)
    code, err = run_case(argv, capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1 and f"argument {named}:" in err
    assert md5_tree(tree) == before


@pytest.mark.parametrize("size", [(48, 32), (1280, 720)], ids=["non-square", "large"])
def test_non_square_and_large_videos_are_scored_with_a_note(size, tree, capsys):
    video = write_mp4(tree / "videos" / "wide.mp4", 40, *size)
    before = md5_tree(tree)
    code, err = run_case(predict(tree, video), capsys)
    assert code == 0, err
    assert err.strip() == (f"note: {video}: {size[0]}x{size[1]} frames are resized to a square "
                           "for the backbone (the aspect ratio is not kept)")
    assert {k: v for k, v in md5_tree(tree).items() if k in before} == before
    assert (tree / "out" / "wide.probabilities.csv").is_file()


def mount_tmpfs(folder: Path, size: str, readonly: bool = False) -> bool:
    folder.mkdir(parents=True, exist_ok=True)
    options = f"size={size}" + (",ro" if readonly else "")
    try:
        done = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(folder)],
                              capture_output=True)
    except OSError:
        return False
    return done.returncode == 0


@pytest.fixture
def small_disk(tmp_path):
    """A 64 kB tmpfs, or None where mounting is not allowed (then errors are injected)."""
    folder = tmp_path / "disk"
    mounted = mount_tmpfs(folder, "64k")
    yield folder, mounted
    if mounted:
        subprocess.run(["umount", "-l", str(folder)], check=False)


@pytest.fixture
def read_only(tmp_path):
    folder = tmp_path / "ro"
    mounted = mount_tmpfs(folder, "64k", readonly=True)
    yield folder, mounted
    if mounted:
        subprocess.run(["umount", "-l", str(folder)], check=False)


def inject(monkeypatch, folder: Path, number: int) -> None:
    """Fail every file creation below ``folder`` with OS error ``number``."""
    real_open = os.open

    def failing_open(path, flags, *args, **kwargs):
        if str(path).startswith(str(folder)) and flags & os.O_CREAT:
            raise OSError(number, os.strerror(number), str(path))
        return real_open(path, flags, *args, **kwargs)

    monkeypatch.setattr(os, "open", failing_open)


def test_full_output_disk_is_exit_1_naming_the_file(tree, small_disk, capsys, monkeypatch):
    folder, mounted = small_disk
    out = folder / "predictions"
    if mounted:
        (folder / "filler").write_bytes(b"\0" * (64 * 1024 - 4096))  # leave less than the CSV
    else:
        def full(fd):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

        monkeypatch.setattr(os, "fsync", full)
    write_mp4(tree / "videos" / "long.mp4", 400)
    before = md5_tree(tree, folder)
    argv = predict(tree, tree / "videos" / "long.mp4")
    argv[argv.index("--out") + 1] = str(out)
    code, err = run_case(argv, capsys)
    assert code == 1, err
    assert len(err.strip().splitlines()) == 1 and str(out / "long.probabilities.csv") in err
    assert os.strerror(errno.ENOSPC) in err
    assert md5_tree(tree, folder) == before  # no partial file, nothing else touched


def test_read_only_output_is_refused_before_the_work(tree, read_only, capsys, monkeypatch):
    folder, mounted = read_only
    if not mounted:
        folder.mkdir()
        inject(monkeypatch, folder, errno.EROFS)
    before = md5_tree(tree)
    code, err = run_case(evaluate_synth(tree, "--out", str(folder / "metrics.json")), capsys)
    assert code == 2, err
    assert err.strip() == (f"timid evaluate: error: {folder}: cannot write here "
                           f"({os.strerror(errno.EROFS)})")
    assert md5_tree(tree) == before


# --- untrusted input: names that would leave the data root, links, locks, rates, sizes ------

OUTSIDE_FILE = "outside/escape.json"
UNSAFE = {  # name: (manifest edit, the entry the message must quote)
    "traversal-id": (lambda m, tree: m["episodes"][0].update(id="../../../outside/escape"),
                     "'../../../outside/escape'"),
    "absolute-id": (lambda m, tree: m["episodes"][0].update(id=str(tree / "abs")), "abs'"),
    "view-with-separator": (lambda m, tree: m["episodes"][0].update(views=["../top"]), "'../top'"),
    "task-dot-dot": (lambda m, tree: m["episodes"][0].update(task=".."), "task '..'"),
    "dataset-name": (lambda m, tree: m.update(name="../x"), "dataset name '../x'"),
}


def manifest_commands(tree: Path) -> dict[str, tuple[list[str], Path]]:
    """Every command that reads a manifest, and the manifest it reads (``tiny``: a copy)."""
    data = tree / "data"
    tiny = paths.manifest_path("tiny", data)
    recipe = tree / "recipe.json"
    return {
        "verify": (["verify", "--dataset", "synth", "--profile", "tiny", "--data-root", str(data)],
                   paths.manifest_path("synth", data)),
        "extract": (["extract", "--dataset", "synth", "--profile", "tiny", "--data-root",
                     str(data), "--no-progress"], paths.manifest_path("synth", data)),
        "train": (train_synth(tree), paths.manifest_path("synth", data)),
        "evaluate": (evaluate_synth(tree), paths.manifest_path("synth", data)),
        "sweep": (["sweep", "--dataset", "synth", "--grid", "lr=1e-4", "--out", str(tree / "sw"),
                   "--profile", "tiny", "--data-root", str(data)], paths.manifest_path("synth", data)),
        "generate": (["generate", "--profile", "tiny", "--data-root", str(data), "--no-progress"],
                     tiny),
        "generate-recipe": (["generate", "--manifest", str(recipe), "--data-root",
                             str(tree / "rebuilt"), "--no-progress"], recipe),
    }


@pytest.mark.parametrize("command", ["verify", "extract", "train", "evaluate", "sweep", "generate",
                                     "generate-recipe"])
@pytest.mark.parametrize("unsafe", UNSAFE)
def test_an_unsafe_name_in_a_manifest_is_refused_before_any_file_is_touched(unsafe, command, tree,
                                                                            capsys):
    edit, quoted = UNSAFE[unsafe]
    argv, manifest_file = manifest_commands(tree)[command]
    manifest = read_json(paths.manifest_path("synth", tree / "data"))
    manifest["config"] = {"profile": "tiny", "dataset": {}}
    edit(manifest, tree)
    atomic_write_json(manifest_file, manifest)
    (tree / OUTSIDE_FILE).parent.mkdir()
    (tree / OUTSIDE_FILE).write_text("{}")
    before = md5_tree(tree)
    code, err = run_case(argv, capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert err.startswith(f"timid {argv[0]}: error: {manifest_file}: ") and quoted in err, err
    assert "not a safe name" in err, err
    assert md5_tree(tree) == before and not list(tree.glob("abs__*"))


def test_an_unsafe_episode_name_in_a_release_list_is_refused(tmp_path, capsys):
    from test_data import make_release_tree

    make_release_tree(tmp_path)
    listing = tmp_path / "release" / "mutex" / "train_list.list"
    listing.write_text(listing.read_text() + "/x/episode_..%2f_i3d_0.npy\n")
    code, err = run_case(["train", "--dataset", "release:mutex", "--task", "mutex", "--profile",
                          "tiny", "--epochs", "1", "--out", str(tmp_path / "run"),
                          "--data-root", str(tmp_path)], capsys)
    assert code == 2 and f"{listing}:" in err and "episode id '..%2f' is not a safe name" in err, err


@pytest.mark.parametrize("command, linked", [
    (["generate", "--profile", "tiny", "--no-progress"], "tiny/labels"),
    (["generate", "--profile", "tiny", "--no-progress"], "tiny/traces"),
    (["extract", "--dataset", "synth", "--profile", "tiny", "--no-progress"],
     f"features/synth/{REAL_BACKBONE}"),
], ids=["generate-labels", "generate-traces", "extract-features"])
def test_a_folder_linked_outside_its_dataset_is_refused(command, linked, tree, capsys):
    outside = tree / "outside"
    outside.mkdir()
    (outside / "kept.npy").write_bytes(b"keep me")
    link = tree / "data" / linked
    link.parent.mkdir(parents=True, exist_ok=True)
    shutil.rmtree(link, ignore_errors=True)
    link.symlink_to(outside, target_is_directory=True)
    before = md5_tree(tree)
    code, err = run_case([*command, "--data-root", str(tree / "data")], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert f"{link}: resolves to {outside.resolve()}, outside" in err, err
    assert md5_tree(tree) == before and sorted(p.name for p in outside.iterdir()) == ["kept.npy"]


HOLD = ("import sys, time; from timid.locks import exclusive\n"
        "with exclusive(sys.argv[1], 'test'):\n"
        "    print('held', flush=True); time.sleep(float(sys.argv[2]))\n")


def holder(lock: Path, seconds: float) -> subprocess.Popen:
    """A process holding ``lock`` for ``seconds``, once it said so."""
    process = subprocess.Popen([sys.executable, "-c", HOLD, str(lock), str(seconds)],
                               stdout=subprocess.PIPE, text=True)
    assert process.stdout.readline().strip() == "held"
    return process


@pytest.mark.parametrize("command", ["train", "extract", "generate"])
def test_a_second_process_is_told_who_holds_the_lock_and_exits_1(command, tree, capsys):
    from timid.locks import dataset_lock, run_lock

    argv = {"train": train_synth(tree),
            "extract": ["extract", "--dataset", "synth", "--profile", "tiny",
                        "--data-root", str(tree / "data")],
            "generate": ["generate", "--profile", "tiny", "--data-root", str(tree / "data")]}[command]
    lock = {"train": run_lock(tree / "runs" / "new"), "extract": dataset_lock("synth", tree / "data"),
            "generate": dataset_lock("tiny", tree / "data")}[command]
    process = holder(lock, 60)
    try:
        before = md5_tree(tree)
        code, err = run_case(argv, capsys)
    finally:
        process.kill()
        process.wait()
    assert code == 1 and len(err.strip().splitlines()) == 1, err
    assert f"in use by process {process.pid} (lock {lock})" in err and "--wait" in err, err
    assert md5_tree(tree) == before


def test_with_wait_the_second_process_waits_for_the_first(tree, capsys):
    from timid.locks import run_lock

    process = holder(run_lock(tree / "runs" / "new"), 2)
    code, err = run_case(train_synth(tree) + ["--wait"], capsys)
    process.wait()
    assert code == 0 and f"waiting for process {process.pid}" in err, err
    assert (tree / "runs" / "new" / "metrics.json").is_file()


def test_a_lock_left_by_a_killed_process_is_taken_over(tmp_path):
    from timid.locks import exclusive

    lock = tmp_path / ".d.lock"
    process = holder(lock, 60)
    process.kill()
    process.wait()
    assert lock.is_file()  # left behind, naming a pid that no longer runs
    with exclusive(lock, "dataset d"):
        assert str(os.getpid()) in lock.read_text()
    assert not lock.exists()


def no_rate_avi(path: Path, rate: int = 0) -> Path:
    """An MJPEG AVI whose headers declare ``rate`` frames per second (0: none, and OpenCV
    then reports the 25 FFmpeg assumes)."""
    writer = cv2.VideoWriter(str(path.with_suffix(".tmp.avi")), cv2.VideoWriter_fourcc(*"MJPG"), 8,
                             (32, 32))
    for i in range(40):
        writer.write(np.full((32, 32, 3), (7 * i) % 255, dtype=np.uint8))
    writer.release()
    data = bytearray(path.with_suffix(".tmp.avi").read_bytes())
    path.with_suffix(".tmp.avi").unlink()
    main_header, stream = data.find(b"avih"), data.find(b"strh")
    data[main_header + 8:main_header + 12] = (0).to_bytes(4, "little")  # no frame period
    data[stream + 28:stream + 36] = (1).to_bytes(4, "little") + rate.to_bytes(4, "little")
    path.write_bytes(data)
    return path


def monitor_argv(tree: Path, source: str, *extra: str) -> list[str]:
    return ["monitor", source, "--task", "mutex", "--ckpt",
            str(tree / "runs" / "real" / "checkpoints" / "best.ckpt"), "--quiet", *extra]


@pytest.mark.parametrize("rate, words", [(0, "the container declares no frame rate (OpenCV guesses 25 fps)"),
                                         (2147483647, "frame rate 2.14748e+09 fps is implausible (outside 1-240)")])
@pytest.mark.parametrize("command", ["predict", "monitor"])
def test_an_implausible_frame_rate_is_an_error_naming_fps(command, rate, words, tree, capsys):
    video = no_rate_avi(tree / "videos" / "rate.avi", rate)
    argv = predict(tree, video) if command == "predict" else monitor_argv(tree, str(video))
    before = md5_tree(tree)
    code, err = run_case(argv, capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert err.strip() == f"timid {command}: error: {video}: {words}; pass --fps with the right one"
    assert md5_tree(tree) == before
    code, err = run_case(argv + ["--fps", "8"], capsys)  # the override
    assert code == 0, err


@pytest.mark.parametrize("stream", [b"\0" * (32 * 32 * 3 * 20 + 100), b"garbage, not frames\n" * 7],
                         ids=["ends-inside-a-frame", "garbage"])
def test_monitor_of_a_broken_stream_exits_2_after_its_summary(stream, tree, capsys, monkeypatch):
    import io

    monkeypatch.setattr("sys.stdin", type("Stdin", (), {"buffer": io.BytesIO(stream)})())
    code = main(monitor_argv(tree, "-", "--size", "32x32"))
    out = capsys.readouterr().out
    assert code == 2 and "stdin: source broke: stdin: the stream ended inside a frame" in out, out


def test_monitor_refuses_a_huge_frame_size_before_allocating(tree, capsys):
    code, err = run_case(monitor_argv(tree, "-", "--size", "100000x100000"), capsys)
    assert code == 2 and err.strip() == ("timid monitor: error: --size 100000x100000: frames larger "
                                         "than 16384x16384 are not video frames"), err


def test_ctrl_c_during_extract_says_what_was_kept_and_how_to_resume(tree, capsys, monkeypatch):
    import signal

    from timid.features import cache
    from timid.manifest import Episode, Manifest, save_manifest

    data = tree / "data"
    episodes = [Episode(id=f"e{i}", task="mutex", layout=0, domain="sim", label=0, split="train",
                        n_frames=32, fps=8, views=("top",)) for i in range(3)]
    save_manifest(Manifest(name="clip", config={}, episodes=episodes), data)
    for ep in episodes:
        paths.video_path("clip", ep.id, "top", data).parent.mkdir(parents=True, exist_ok=True)
        write_mp4(paths.video_path("clip", ep.id, "top", data), 32)
    real_job = cache.extract_video_job

    def job_then_ctrl_c(backbone, job):
        record = real_job(backbone, job)
        os.kill(os.getpid(), signal.SIGINT)
        return record

    monkeypatch.setattr(cache, "extract_video_job", job_then_ctrl_c)
    # the command must put back the handler it found: Python's own here (a process started in
    # the background of a shell finds SIGINT ignored, so the test sets it and restores it after)
    found = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        code, err = run_case(["extract", "--dataset", "clip", "--profile", "tiny", "--no-progress",
                              "--data-root", str(data)], capsys)
        after = signal.getsignal(signal.SIGINT)
    finally:
        signal.signal(signal.SIGINT, found)
    assert code == 130, err
    assert err.strip().splitlines()[-1] == (
        "timid extract: interrupted: the features of 1 of 3 videos are kept (each written whole); "
        "run the same command again to extract the other 2")
    assert after is signal.default_int_handler


def test_unreadable_test_labels_stop_training_before_the_first_epoch(tree, capsys):
    path = synth_file(tree, "labels", "test")
    np.save(path, np.array([0, 1, None], dtype=object), allow_pickle=True)
    code, err = run_case(train_synth(tree), capsys)
    assert code == 2 and f"{path}: not a readable .npy array" in err, err
    assert not (tree / "runs" / "new" / "checkpoints").exists()  # no epoch was run


def test_a_data_root_that_is_a_file_is_named(tree, capsys, monkeypatch):
    monkeypatch.setenv("TIMID_DATA", str(tree / "videos" / "good.mp4"))
    code, err = run_case(["verify", "--profile", "tiny"], capsys)
    assert code == 2 and err.strip() == (f"timid verify: error: {tree / 'videos' / 'good.mp4'}: "
                                         "the data root ($TIMID_DATA) is not a folder"), err


def test_a_failed_download_leaves_no_folder(tmp_path, capsys):
    code, err = run_case(["download", "--source", str(tmp_path / "absent"),
                          "--data-root", str(tmp_path / "data")], capsys)
    assert code == 2 and "source folder not found" in err, err
    assert list(tmp_path.iterdir()) == []
