"""`timid extract`: profile defaults, overrides, prompt features, one-line errors."""

from __future__ import annotations

import json

from test_features_support import make_dataset

from timid import paths
from timid.cli import main
from timid.features.cache import metadata_path


def test_extract_uses_the_profile_and_writes_prompts(tmp_path, capsys):
    make_dataset(tmp_path, name="tiny", episodes=2)
    code = main(["extract", "--profile", "tiny", "--data-root", str(tmp_path), "--no-progress",
                 "--precision", "fp32"])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "4 extracted" in out
    meta = json.loads(metadata_path(paths.feature_path(
        "tiny", "efficientnet_lite0", "ep000", "top", tmp_path)).read_text())
    assert (meta["input_size"], meta["frames_per_segment"], meta["precision"]) == (96, 2, "fp32")
    for task in ("mutex", "ordering"):
        assert paths.prompt_feature_path("tiny", "minilm", task, tmp_path).is_file()


def test_failed_videos_give_exit_status_1_and_are_listed(tmp_path, capsys):
    make_dataset(tmp_path, name="unit", episodes=1)
    paths.video_path("unit", "ep000", "top", tmp_path).write_bytes(b"")
    code = main(["extract", "--profile", "tiny", "--dataset", "unit", "--data-root",
                 str(tmp_path), "--no-progress"])
    out = capsys.readouterr().out
    assert code == 1 and "failed:" in out and "empty file" in out


def test_missing_dataset_and_bad_weights_are_one_line_errors(tmp_path, capsys):
    assert main(["extract", "--dataset", "nothing", "--data-root", str(tmp_path)]) == 2
    assert "no manifest" in capsys.readouterr().err
    make_dataset(tmp_path, name="unit", episodes=1)
    assert main(["extract", "--profile", "tiny", "--dataset", "unit", "--data-root",
                 str(tmp_path), "--weights", str(tmp_path / "none.pth")]) == 2
    assert "weights file not found" in capsys.readouterr().err


def test_extract_features_strict_names_the_unreadable_video_and_otherwise_writes_prompts(tmp_path):
    import pytest

    from timid.errors import TimidError
    from timid.features.cache import extract_features
    from timid.profiles import get_profile

    config = get_profile("tiny").features
    make_dataset(tmp_path, name="unit", episodes=1)
    summary = extract_features("unit", config, root=tmp_path, progress=False)
    assert not summary["failed"] and set(summary["prompts"]) == {"mutex"}  # the one task of its episode
    assert summary["prompts"]["mutex"] == paths.prompt_feature_path("unit", "minilm", "mutex", tmp_path)
    make_dataset(tmp_path, name="bad", episodes=1)
    paths.video_path("bad", "ep000", "top", tmp_path).write_bytes(b"")
    with pytest.raises(TimidError, match=r"bad: 1 video\(s\) could not be read: .*ep000.*empty file"):
        extract_features("bad", config, root=tmp_path, strict=True, progress=False)
