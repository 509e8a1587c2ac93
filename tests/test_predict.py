"""`timid predict`: a raw video to per-frame probabilities, CSV, plot and intervals.

The feature extractor is replaced by a fake (the real backbones are tested with
the features stage); the video file and everything after extraction are real.
"""

from __future__ import annotations

import cv2
import numpy as np
import pandas as pd
import pytest

from timid.cli import main
from timid.data import LoadedVideo
from timid.engine import load
from timid.engine import predict as predict_video
from timid.errors import TimidError
from timid.features import backbones
from timid.predict import mistake_intervals, video_item

N_FRAMES, FPS, SEGMENTS = 168, 8, 10  # 10 full segments + a tail of 8 frames (kept: 8 >= 16/2)


class FakeReader:
    def __init__(self, path):
        self.path, self.n_frames = path, 0


class FakeBackbone:
    """Stands in for the extractor named in the checkpoint: fixed features, real frame count."""

    def __init__(self, meta, features):
        self.meta, self.features = meta, features

    def segment_reader(self, path):
        return FakeReader(path)

    def extract_video_from(self, reader):
        capture = cv2.VideoCapture(str(reader.path))
        while capture.grab():
            reader.n_frames += 1
        capture.release()
        return self.features


@pytest.fixture
def video(tmp_path):
    path = tmp_path / "clip.mp4"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), FPS, (32, 32))
    for i in range(N_FRAMES):
        writer.write(np.full((32, 32, 3), i % 255, dtype=np.uint8))
    writer.release()
    return path


@pytest.fixture
def features(monkeypatch):
    feats = np.random.default_rng(0).normal(size=(SEGMENTS + 1, 16)).astype(np.float32)
    monkeypatch.setattr(backbones, "backbone_from_metadata", lambda meta, **_: FakeBackbone(meta, feats))
    return feats


def test_mistake_intervals():
    probs = np.array([0.1, 0.6, 0.7, 0.2, 0.5, 0.5, 0.4, 0.9])
    assert mistake_intervals(probs, fps=2) == [(0.5, 1.5), (2.0, 3.0), (3.5, 4.0)]
    assert mistake_intervals(np.zeros(4), fps=2) == []


def test_predict_video_scores_every_frame(checkpoint, video, features):
    prediction = predict_video(video, checkpoint, "mutex")
    expected = load(checkpoint).score_video(LoadedVideo("clip", -1, features))
    assert prediction.frame_probabilities.shape == (N_FRAMES,)
    np.testing.assert_allclose(prediction.frame_probabilities[::16], expected, rtol=1e-6)
    assert prediction.fps == pytest.approx(FPS)
    assert prediction.intervals == mistake_intervals(prediction.frame_probabilities, FPS)


# 11 segment probabilities planted in the loaded model: runs at 0.7, 0.5 (the default threshold is
# inclusive) and 0.9; 0.49 just below. 168 frames at 8 fps: 10 full segments and a kept tail of 8 frames.
PLANTED = np.array([0.1, 0.7, 0.7, 0.3, 0.5, 0.2, 0.49, 0.9, 0.1, 0.1, 0.4])


@pytest.mark.parametrize("planted,printed", [
    (PLANTED, "clip.mp4: mutex mistake at 2.00-6.00 s, 8.00-10.00 s, 14.00-16.00 s"),
    (np.minimum(PLANTED, 0.45), "clip.mp4: no mutex mistake (max probability 0.45 < 0.5)"),
])
def test_cli_at_the_default_threshold_on_a_planted_profile(checkpoint, video, features, tmp_path, capsys,
                                                           monkeypatch, planted, printed):
    monkeypatch.setattr(type(load(checkpoint)), "score_video", lambda self, item: planted)
    out = tmp_path / "pred"
    # no --task: the checkpoint was trained for one and says which
    assert main(["predict", str(video), "--ckpt", str(checkpoint), "--out", str(out)]) == 0
    table = pd.read_csv(out / "clip.probabilities.csv")
    assert list(table.columns) == ["frame", "time_s", "probability"]
    assert table["frame"].tolist() == list(range(N_FRAMES))
    np.testing.assert_allclose(table["time_s"], np.arange(N_FRAMES) / FPS, atol=1e-4)
    want = np.r_[np.repeat(planted[:10], 16), np.full(8, planted[10])]
    np.testing.assert_allclose(table["probability"], want, atol=1e-6)
    assert (out / "clip.probabilities.png").read_bytes()[:4] == b"\x89PNG"
    assert printed in capsys.readouterr().out


def test_task_the_checkpoint_was_not_trained_for(checkpoint, video, features, capsys):
    with pytest.raises(TimidError, match="trained for task 'mutex', not 'ordering'"):
        predict_video(video, checkpoint, "ordering")
    assert main(["predict", str(video), "--task", "ordering", "--ckpt", str(checkpoint)]) == 2


def test_features_of_the_wrong_dimension(checkpoint, video, monkeypatch):
    wrong = np.zeros((SEGMENTS + 1, 12), dtype=np.float32)
    monkeypatch.setattr(backbones, "backbone_from_metadata", lambda meta, **_: FakeBackbone(meta, wrong))
    with pytest.raises(TimidError, match="expects dimension 16"):
        predict_video(video, checkpoint, "mutex")


class _Module:
    """What video_item reads of a loaded model: its inputs and its checkpoint's feature metadata."""

    def __init__(self, inputs, meta):
        self.inputs, self.feature_meta = inputs, meta


def test_a_video_becomes_the_item_a_features_model_reads(video, features):
    item, n_frames = video_item(_Module("features", {"backbone": "fake", "segment_length": 8}),
                                video, "ordering", "model.ckpt")
    assert n_frames == N_FRAMES
    assert item == LoadedVideo("clip", -1, features, None, video, "", 8, "ordering")
    default, _ = video_item(_Module("features", {"backbone": "fake"}), video, "mutex", "model.ckpt")
    assert default.segment_length == 16 and default.task == "mutex"
    with pytest.raises(TimidError, match=r"^model\.ckpt: the checkpoint does not name its feature backbone$"):
        video_item(_Module("features", {}), video, "mutex", "model.ckpt")


def test_a_frames_model_reads_the_video_file_itself(video, monkeypatch):
    def no_backbone(meta, **_):
        raise AssertionError("a frames model needs no feature backbone")

    monkeypatch.setattr(backbones, "backbone_from_metadata", no_backbone)
    item, n_frames = video_item(_Module("frames", {}), video, "mutex", "model.ckpt")
    assert n_frames == N_FRAMES
    assert item == LoadedVideo("clip", -1, None, None, video, "", 16, "mutex")
