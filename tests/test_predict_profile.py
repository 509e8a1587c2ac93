"""`predict`'s frames, intervals, CSV and summary on a planted probability profile, by hand.

The profile has segments just below (0.49), at (0.5) and above (0.7) the default threshold and a
kept partial tail, so the default threshold, its inclusiveness and the frame times all show.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest

from timid.metrics import segments_to_frames
from timid.predict import DEFAULT_THRESHOLD, Prediction, mistake_intervals, video_fps, write_prediction_csv
from timid.videoio import VideoError

FPS = 8
SEGMENT_PROBABILITIES = np.array([0.1, 0.7, 0.49, 0.5, 0.2])
N_FRAMES = 4 * 16 + 9  # a tail of 9 frames is kept as a fifth segment
FRAMES = [0.1] * 16 + [0.7] * 16 + [0.49] * 16 + [0.5] * 16 + [0.2] * 9
INTERVALS = [(2.0, 4.0), (6.0, 8.0)]  # frames 16-31 and 48-63 at 8 fps


def planted(task="mutex", threshold=DEFAULT_THRESHOLD):
    frames = segments_to_frames(SEGMENT_PROBABILITIES, N_FRAMES)
    return Prediction(Path("clip.mp4"), task, FPS, frames, threshold,
                      mistake_intervals(frames, FPS, threshold))


def test_default_threshold_is_one_half():
    assert DEFAULT_THRESHOLD == 0.5


def test_frames_and_intervals_of_the_planted_profile_at_the_default_threshold():
    prediction = planted()
    assert prediction.frame_probabilities.tolist() == FRAMES
    assert prediction.intervals == INTERVALS
    assert prediction.has_mistake
    assert prediction.summary() == "clip.mp4: mutex mistake at 2.00-4.00 s, 6.00-8.00 s"


def test_csv_holds_each_frames_time_and_probability(tmp_path):
    path = write_prediction_csv(planted(), tmp_path)
    assert path == tmp_path / "clip.probabilities.csv"
    table = pd.read_csv(path)
    assert list(table.columns) == ["frame", "time_s", "probability"]
    assert table["frame"].tolist() == list(range(N_FRAMES))
    np.testing.assert_allclose(table["time_s"], np.arange(N_FRAMES) / FPS, atol=1e-4)
    np.testing.assert_allclose(table["probability"], FRAMES, atol=1e-6)
    assert path.read_text().splitlines()[17] == "16,2.0000,0.700000"


def test_no_mistake_summary_gives_the_highest_probability():
    frames = np.array([0.1] * 10 + [0.42] * 3 + [0.3] * 5)
    prediction = Prediction(Path("clip.mp4"), "ordering", FPS, frames, DEFAULT_THRESHOLD,
                            mistake_intervals(frames, FPS))
    assert not prediction.has_mistake and prediction.intervals == []
    assert prediction.summary() == "clip.mp4: no ordering mistake (max probability 0.42 < 0.5)"


@pytest.mark.parametrize("frames,want", [
    ([0.9, 0.9, 0.1, 0.1], [(0.0, 0.25)]),           # starts above: from 0
    ([0.1, 0.1, 0.6, 0.6], [(0.25, 0.5)]),           # ends above: to the video's end
    ([0.5, 0.4999, 0.5, 0.5], [(0.0, 0.125), (0.25, 0.5)]),  # inclusive at 0.5
    ([0.6] * 4, [(0.0, 0.5)]),
])
def test_interval_edges_by_hand(frames, want):
    assert mistake_intervals(np.array(frames), fps=8) == want


def test_fps_is_read_from_the_file_and_a_missing_file_is_named(tmp_path):
    path = tmp_path / "clip.mp4"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 12, (16, 16))
    for _ in range(5):
        writer.write(np.zeros((16, 16, 3), dtype=np.uint8))
    writer.release()
    assert video_fps(path, fallback=3) == pytest.approx(12.0)
    assert video_fps(path, fallback=3, given=7.5) == 7.5
    with pytest.raises(VideoError, match="missing.mp4: video not found"):
        video_fps(tmp_path / "missing.mp4", fallback=3)


class _Capture:
    """A stand-in for cv2.VideoCapture that reports a given fps, opened or not."""

    def __init__(self, opened, fps):
        self.opened, self.fps = opened, fps

    def isOpened(self):
        return self.opened

    def get(self, prop):
        assert prop == cv2.CAP_PROP_FPS
        return self.fps

    def release(self):
        pass


@pytest.mark.parametrize("fps,want", [(1.0, 1.0), (25.0, 25.0), (240.0, 240.0), (-1.0, 3.0),
                                      (0.0, 3.0)])
def test_fps_falls_back_when_the_file_reports_no_positive_rate(monkeypatch, tmp_path, fps, want):
    (tmp_path / "any.mp4").write_bytes(b"not empty")
    monkeypatch.setattr(cv2, "VideoCapture", lambda path: _Capture(True, fps))
    assert video_fps(tmp_path / "any.mp4", fallback=3) == want


@pytest.mark.parametrize("opened,fps,message", [
    (True, 0.5, "0.5 fps is implausible"), (True, 240.5, "240.5 fps is implausible"),
    (False, 25.0, "not a readable video")])
def test_an_unreadable_file_or_implausible_rate_is_named(monkeypatch, tmp_path, opened, fps, message):
    (tmp_path / "any.mp4").write_bytes(b"not empty")
    monkeypatch.setattr(cv2, "VideoCapture", lambda path: _Capture(opened, fps))
    with pytest.raises(VideoError, match=message):
        video_fps(tmp_path / "any.mp4", fallback=3)
