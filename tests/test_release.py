"""The release adapter on the authors' real annotation files with a fake feature tree."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from timid import release
from timid.cli import main
from timid.errors import TimidError
from timid.paths import REPO_ROOT
from timid.release import BENCHMARKS, ReleaseVideo, fetch_release, load_release_prompts, load_release_split, release_dir

ANNOTATIONS = REPO_ROOT.parent / "shared" / "reference" / "timid-release"


@pytest.fixture(scope="module", autouse=True)
def _annotations_present():
    """Skipped without the release's annotation files, except under CI=true where that fails."""
    if not ANNOTATIONS.is_dir():
        message = f"{ANNOTATIONS} (the release's annotation files, from ../shared) is absent"
        if os.environ.get("CI") == "true":
            pytest.fail(f"{message}: required under CI=true")
        pytest.skip(message)


def _ids_in_order(list_file: Path) -> list[str]:
    ids: list[str] = []
    for line in list_file.read_text().split():
        episode = line.split("_i3d_")[0].removeprefix("episode_")
        if not ids or ids[-1] != episode:
            ids.append(episode)
    return ids


def _fake_features(folder: Path, list_file: Path, lengths: list[int]) -> None:
    """Sparse (T, 1024) float32 crop files under features/, T from ``lengths`` in list order."""
    for episode, length in zip(_ids_in_order(list_file), lengths):
        for crop in range(10):
            path = folder / "features" / f"episode_{episode}_i3d_{crop}.npy"
            path.parent.mkdir(parents=True, exist_ok=True)
            array = np.lib.format.open_memmap(path, mode="w+", dtype=np.float32,
                                              shape=(length, 1024))
            array[0, 0] = crop  # marks the crop, the rest stays sparse zeros
            del array


def _split_lengths(total_segments: int, videos: int) -> list[int]:
    base, extra = divmod(total_segments, videos)
    return [base + (1 if i < extra else 0) for i in range(videos)]


@pytest.fixture(scope="module")
def release_root(tmp_path_factory) -> Path:
    """A data root whose release/ holds the real annotations and a fake feature tree."""
    root = tmp_path_factory.mktemp("data")
    fetch_release(root, source=ANNOTATIONS)
    for benchmark in BENCHMARKS:
        folder = release_dir(root) / benchmark
        for list_file in sorted(folder.glob("*.list")):
            videos = len(_ids_in_order(list_file))
            if list_file.name.startswith("test"):
                total = len(np.load(folder / "gt.npy", mmap_mode="r")) // 16
                lengths = _split_lengths(total, videos)
            else:
                lengths = [3] * videos
            _fake_features(folder, list_file, lengths)
    return root


@pytest.mark.parametrize("benchmark", BENCHMARKS)
def test_every_test_video_has_features_prompts_and_frame_labels_of_consistent_length(
        release_root, benchmark):
    videos = load_release_split(release_root, benchmark, "test")
    labels = json.loads((ANNOTATIONS / "video_labels.json").read_text())[benchmark]
    assert len(videos) == len(_ids_in_order(next((ANNOTATIONS / benchmark).glob("test*.list"))))
    gt = np.load(ANNOTATIONS / benchmark / "gt.npy")
    assert sum(len(v.frame_labels) for v in videos) == len(gt)
    prompts = load_release_prompts(release_root, benchmark)
    assert prompts.shape == (2, 512) and prompts.dtype == np.float32
    for video in videos:
        features = video.load_features()
        assert features.shape == (10, video.num_segments, 1024) and features.dtype == np.float32
        assert list(features[:, 0, 0]) == list(range(10))  # crops in crop order
        assert len(video.frame_labels) == 16 * features.shape[1]
        assert video.label == labels[video.id]
    # the concatenation of the slices, in list order, is the ground truth itself
    np.testing.assert_array_equal(np.concatenate([v.frame_labels for v in videos]), gt)


@pytest.mark.parametrize("benchmark", ["mutex", "ordering", "bridge"])
def test_train_split_has_video_labels_and_no_frame_labels(release_root, benchmark):
    videos = load_release_split(release_root, benchmark, "train")
    assert videos and all(v.frame_labels is None for v in videos)
    assert {v.label for v in videos} == {0, 1}
    assert all(isinstance(v, ReleaseVideo) and len(v.feature_paths) == 10 for v in videos)


def test_real_benchmarks_have_no_train_split(release_root):
    with pytest.raises(FileNotFoundError, match="test split only"):
        load_release_split(release_root, "mutex_real", "train")


def test_missing_feature_file_is_named(release_root, tmp_path):
    root = tmp_path / "copy"
    shutil.copytree(release_dir(release_root) / "mutex_real", release_dir(root) / "mutex_real")
    shutil.copy(release_dir(release_root) / "video_labels.json", release_dir(root))
    (release_dir(root) / "mutex_real" / "features" / "episode_000001_i3d_3.npy").unlink()
    with pytest.raises(FileNotFoundError, match="episode_000001_i3d_3.npy"):
        load_release_split(root, "mutex_real", "test")


def test_frame_labels_that_do_not_add_up_are_an_error(release_root, tmp_path):
    root = tmp_path / "copy"
    shutil.copytree(release_dir(release_root) / "ordering_real",
                    release_dir(root) / "ordering_real")
    shutil.copy(release_dir(release_root) / "video_labels.json", release_dir(root))
    gt = release_dir(root) / "ordering_real" / "gt.npy"
    np.save(gt, np.load(gt)[:-16])
    with pytest.raises(TimidError, match="gt.npy"):
        load_release_split(root, "ordering_real", "test")


def test_unknown_benchmark_and_absent_release_are_clear_errors(tmp_path):
    with pytest.raises(TimidError, match="unknown release benchmark"):
        load_release_split(tmp_path, "kitchen", "test")
    with pytest.raises(FileNotFoundError, match="timid download"):
        load_release_split(tmp_path, "mutex", "test")


def test_download_from_a_local_source_copies_the_tree(tmp_path, capsys):
    assert main(["download", "--source", str(ANNOTATIONS), "--data-root", str(tmp_path)]) == 0
    assert "release data in" in capsys.readouterr().out
    for path in ANNOTATIONS.rglob("*"):
        if path.is_file():
            copied = release_dir(tmp_path) / path.relative_to(ANNOTATIONS)
            assert copied.read_bytes() == path.read_bytes()


def test_download_from_a_missing_source_is_a_one_line_error(tmp_path, capsys):
    assert main(["download", "--source", str(tmp_path / "nowhere"), "--data-root",
                 str(tmp_path)]) == 2
    assert "source folder not found" in capsys.readouterr().err


def fake_hub(monkeypatch, files: dict[str, bytes], commit: str = "c0ffee" * 6 + "abcd"):
    """Replace the network side of huggingface_hub: resolving a revision, and the snapshot."""
    import huggingface_hub

    calls = []

    def dataset_info(self, repo_id, revision=None):
        calls.append(("info", repo_id, revision))
        return SimpleNamespace(sha=commit)

    def snapshot_download(**kwargs):
        calls.append(("snapshot", kwargs["repo_id"], kwargs["revision"]))
        for rel, data in files.items():
            (Path(kwargs["local_dir"]) / rel).parent.mkdir(parents=True, exist_ok=True)
            (Path(kwargs["local_dir"]) / rel).write_bytes(data)
        (Path(kwargs["local_dir"]) / ".cache" / "huggingface").mkdir(parents=True)
        return str(kwargs["local_dir"])

    monkeypatch.setattr(huggingface_hub.HfApi, "dataset_info", dataset_info)
    monkeypatch.setattr(huggingface_hub, "snapshot_download", snapshot_download)
    return calls


def pin_file(tmp_path, monkeypatch, **pin):
    path = tmp_path / "release.json"
    path.write_text(json.dumps({"repo_id": "nereagallego/TIMID-data"} | pin))
    monkeypatch.setattr(release, "PIN_FILE", path)


def test_download_from_a_fake_hub_fetches_the_pinned_commit_and_records_every_sha256(
        tmp_path, monkeypatch, capsys):
    files = {"mutex/features/episode_1_i3d_0.npy": b"\x93NUMPY fake", "README.md": b"# data"}
    calls = fake_hub(monkeypatch, files)
    pin_file(tmp_path, monkeypatch, revision="c0ffee" * 6 + "abcd")
    assert main(["download", "--data-root", str(tmp_path / "data")]) == 0
    assert calls == [("info", "nereagallego/TIMID-data", "c0ffee" * 6 + "abcd"),
                     ("snapshot", "nereagallego/TIMID-data", "c0ffee" * 6 + "abcd")]
    target = release_dir(tmp_path / "data")
    lock = json.loads((target / "release-lock.json").read_text())
    assert lock["files"] == {rel: hashlib.sha256(data).hexdigest() for rel, data in files.items()}
    assert lock["fetches"] == [{"repo_id": "nereagallego/TIMID-data",
                                "revision": "c0ffee" * 6 + "abcd", "files": 2}]
    assert sorted(p.name for p in target.iterdir()) == ["README.md", "mutex", "release-lock.json"]
    assert [p.name for p in (tmp_path / "data").iterdir()] == ["release"]  # no staging left


def test_a_branch_is_resolved_and_the_commit_recorded(tmp_path, monkeypatch):
    calls = fake_hub(monkeypatch, {"a.txt": b"a"}, commit="1" * 40)
    pin_file(tmp_path, monkeypatch, revision=None)
    with pytest.raises(TimidError, match="release.json: pins no revision of .*--revision COMMIT"):
        fetch_release(tmp_path)
    assert calls == [] and not (release_dir(tmp_path) / "a.txt").exists()
    fetch_release(tmp_path, revision="main")
    assert calls[-1] == ("snapshot", "nereagallego/TIMID-data", "1" * 40)
    lock = json.loads((release_dir(tmp_path) / "release-lock.json").read_text())
    assert lock["fetches"][0]["revision"] == "1" * 40


def test_a_download_that_differs_from_the_pinned_checksums_changes_nothing(tmp_path, monkeypatch):
    fake_hub(monkeypatch, {"a.txt": b"tampered"}, commit="2" * 40)
    pin_file(tmp_path, monkeypatch, revision="2" * 40,
             files={"a.txt": hashlib.sha256(b"original").hexdigest()})
    with pytest.raises(TimidError, match=r"release/a.txt: the downloaded file's sha256 differs"):
        fetch_release(tmp_path)
    assert not release_dir(tmp_path).exists()  # no folder left behind
    assert sorted(p.name for p in tmp_path.iterdir()) == ["release.json"]


def test_a_fetched_file_that_changes_later_is_named_on_use(tmp_path):
    fetch_release(tmp_path, source=ANNOTATIONS)
    load_release_prompts(tmp_path, "mutex_real")
    gt = release_dir(tmp_path) / "mutex_real" / "gt.npy"
    data = bytearray(gt.read_bytes())
    data[-1] ^= 1
    gt.write_bytes(bytes(data))
    with pytest.raises(TimidError, match=r"mutex_real/gt.npy: sha256 differs from the one "
                                         r"release-lock.json recorded at download"):
        load_release_prompts(tmp_path, "mutex_real")
    gt.unlink()
    with pytest.raises(TimidError, match="mutex_real/gt.npy: missing, but .*release-lock.json"):
        load_release_split(tmp_path, "mutex_real", "test")


def test_failed_download_is_a_clear_error(tmp_path, monkeypatch):
    import huggingface_hub

    def offline(self, *args, **kwargs):
        raise OSError("no network")

    monkeypatch.setattr(huggingface_hub.HfApi, "dataset_info", offline)
    with pytest.raises(TimidError, match="could not download nereagallego/TIMID-data at revision "
                                         "abc.*--source"):
        fetch_release(tmp_path, revision="abc")
    assert list(tmp_path.iterdir()) == []  # no release/ folder left behind
