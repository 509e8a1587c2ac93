"""`timid monitor`: sources, the online encoder against the offline cache, the alarm, the loop, the CLI."""

from __future__ import annotations

import io
import json

import cv2
import numpy as np
import pytest
from test_features_support import write_video

from timid.cli import main
from timid.data import LoadedVideo
from timid.engine import load
from timid.features import backbones
from timid.features.backbones import get_backbone
from timid.monitor.alarm import Alarm, choose_threshold, onset_statistics
from timid.monitor.encoder import SegmentEncoder
from timid.monitor.sources import RawFrameSource, SourceError, open_source, parse_size
from timid.monitor.stream import EventLog, monitor

SMALL = dict(input_size=32, frames_per_segment=2, batch_size=16)
N_FRAMES = 60  # 3 full segments + a tail of 12 frames (kept: 12 >= 8)
CHECKPOINT_DIM = 2560  # the conftest checkpoint reads features of lite0's size, as the monitor encodes them


@pytest.fixture(scope="module")
def lite0():
    return get_backbone("efficientnet_lite0", **SMALL)


@pytest.fixture(scope="module")
def video(tmp_path_factory):
    return write_video(tmp_path_factory.mktemp("monitor") / "clip.mp4", N_FRAMES, fps=8)


def decoded(path):
    capture = cv2.VideoCapture(str(path))
    frames = []
    while True:
        ok, frame = capture.read()
        if not ok:
            return frames
        frames.append(frame)


class FakeCapture:
    """A camera that delivers ``frames`` and then fails to read, like an unplugged device."""

    def __init__(self, frames, opened=True, fps=0.0):
        self.frames, self.opened, self.fps, self.released = list(frames), opened, fps, False

    def isOpened(self):
        return self.opened

    def read(self):
        return (True, self.frames.pop(0)) if self.frames else (False, None)

    def get(self, prop):
        return self.fps if prop == cv2.CAP_PROP_FPS else 0.0

    def release(self):
        self.released = True


# --- sources -------------------------------------------------------------------------------

def test_raw_frames_on_a_stream_are_decoded_to_bgr():
    rgb = np.arange(2 * 3 * 4 * 3, dtype=np.uint8).reshape(2, 3, 4, 3)  # 2 frames of 4x3
    source = open_source("-", size="4x3", fps=5, stdin=io.BytesIO(rgb.tobytes()))
    frames = list(source)
    assert len(frames) == 2 and source.fps == 5
    np.testing.assert_array_equal(frames[1], rgb[1][..., ::-1])
    bgr = list(RawFrameSource(io.BytesIO(rgb.tobytes()), 4, 3, pixel_format="bgr24"))
    np.testing.assert_array_equal(bgr[0], rgb[0])


def test_raw_stream_ending_inside_a_frame_is_a_source_error():
    source = RawFrameSource(io.BytesIO(bytes(4 * 3 * 3 + 5)), 4, 3)
    with pytest.raises(SourceError, match="ended inside a frame .5 of 36 bytes"):
        list(source)


@pytest.mark.parametrize("text", ["224", "axb", "2x2x2"])
def test_bad_frame_size_is_named(text):
    with pytest.raises(SourceError, match="WIDTHxHEIGHT"):
        parse_size(text)


def test_stdin_needs_a_frame_size():
    with pytest.raises(SourceError, match="--size"):
        open_source("-", stdin=io.BytesIO())


def test_camera_index_opens_a_capture_with_that_index():
    asked, frames = [], [np.full((8, 8, 3), i, np.uint8) for i in range(3)]

    def factory(index):
        asked.append(index)
        return FakeCapture(frames, fps=25.0)

    source = open_source("2", capture_factory=factory)
    assert asked == [2] and source.name == "camera 2" and source.fps == 25.0
    assert [int(f[0, 0, 0]) for f in source] == [0, 1, 2]
    source.close()
    assert source.capture.released


def test_camera_that_cannot_be_opened_is_named():
    with pytest.raises(SourceError, match="camera 7: cannot be opened"):
        open_source("7", capture_factory=lambda i: FakeCapture([], opened=False))


# --- encoder ---------------------------------------------------------------------------------

def test_online_segment_vectors_equal_the_offline_features(lite0, video):
    offline = lite0.extract_video(video)  # what the feature cache stores
    encoder = SegmentEncoder(lite0)
    ready_at, online = [], []
    for i, frame in enumerate(decoded(video)):
        vector = encoder.push(frame)
        if vector is not None:
            ready_at.append(i + 1)
            online.append(vector)
    online.append(encoder.finish())
    assert ready_at == [16, 32, 48]  # the moment each segment completes
    assert offline.shape == (4, 2560)
    # equal up to float rounding: the offline pass embeds frames in batches of 16
    np.testing.assert_allclose(np.stack(online), offline, rtol=1e-5, atol=2e-5)


def test_a_tail_shorter_than_half_a_segment_is_dropped(lite0):
    encoder = SegmentEncoder(lite0)
    for _ in range(16 + 7):
        encoder.push(np.zeros((40, 40, 3), np.uint8))
    assert encoder.finish() is None


def test_clip_backbones_embed_the_window_when_it_completes(tmp_path, video):
    from transformers import VideoMAEConfig, VideoMAEModel

    config = VideoMAEConfig(image_size=32, patch_size=16, num_frames=4, tubelet_size=2,
                            hidden_size=32, num_hidden_layers=1, num_attention_heads=2,
                            intermediate_size=37)
    VideoMAEModel(config).save_pretrained(tmp_path / "videomae-tiny-random")
    backbone = get_backbone("videomae", str(tmp_path / "videomae-tiny-random"))
    encoder = SegmentEncoder(backbone)
    online = [v for v in map(encoder.push, decoded(video)) if v is not None] + [encoder.finish()]
    np.testing.assert_allclose(np.stack(online), backbone.extract_video(video), rtol=1e-5,
                               atol=1e-5)


# --- alarm -----------------------------------------------------------------------------------

def test_alarm_hysteresis_by_hand():
    alarm = Alarm(threshold=0.5, hysteresis=0.1, fall=2)
    changes = [alarm.update(p) for p in [0.2, 0.7, 0.45, 0.3, 0.7, 0.3, 0.35, 0.6]]
    # 0.45 is above 0.4 (no clearing run); 0.3 alone does not clear; 0.3, 0.35 does
    assert changes == [None, "raised", None, None, None, None, "cleared", "raised"]


def test_alarm_with_rise_two_ignores_one_noisy_segment():
    alarm = Alarm(threshold=0.5, rise=2)
    assert alarm.first_alarm([0.1, 0.9, 0.1, 0.6, 0.8]) == 4


def test_threshold_chosen_on_validation_separates_the_videos():
    videos = [(0, np.array([0.1, 0.3])), (0, np.array([0.2, 0.25])),
              (1, np.array([0.2, 0.6])), (1, np.array([0.7, 0.4]))]
    # every threshold in (0.3, 0.6] separates them: grid 0.31..0.60, median 0.45 or 0.46
    assert 0.45 <= choose_threshold(videos) <= 0.46
    with pytest.raises(ValueError, match="normal and mistake"):
        choose_threshold(videos[:2])


def test_onset_statistics_by_hand():
    frames = np.repeat([0, 0, 1, 1], 16)  # onset at segment 2
    videos = [(1, np.array([0.1, 0.2, 0.9, 0.9]), frames),   # on time: delay 0
              (1, np.array([0.1, 0.2, 0.3, 0.3]), frames),   # missed
              (1, np.array([0.1, 0.2, 0.3, 0.8]), frames),   # delay 1
              (1, np.array([0.9, 0.2, 0.3, 0.8]), frames),   # early: delay -2
              (0, np.array([0.1, 0.6, 0.1, 0.1]), np.zeros(64)),
              (0, np.array([0.1, 0.1, 0.1, 0.1]), np.zeros(64))]
    stats = onset_statistics(videos, Alarm(0.5), fps=8)
    assert stats["within_one"] == 2 / 4 and stats["missed"] == 1 and stats["early"] == 1
    assert stats["median_delay_segments"] == 0 and stats["median_delay_seconds"] == 0
    assert stats["false_alarm_rate"] == 0.5


# --- the loop ---------------------------------------------------------------------------------

class ConstantScorer:
    def __init__(self, values):
        self.values = iter(values)

    def push(self, vector):
        return next(self.values)


def frames_then(n, error):
    for i in range(n):
        yield np.full((40, 40, 3), i % 255, np.uint8)
    raise error


@pytest.mark.parametrize("error, ended", [(KeyboardInterrupt(), "interrupted"),
                                          (SourceError("cam: unplugged"), "source broke: cam")])
def test_interrupt_or_break_ends_with_a_summary_and_keeps_the_events(lite0, tmp_path, error,
                                                                      ended):
    log = EventLog(tmp_path / "events.jsonl")
    summary = monitor(frames_then(40, error), SegmentEncoder(lite0), ConstantScorer([0.2, 0.9]),
                      Alarm(0.5), fps=8, on_event=lambda e: log.write(e.to_json()))
    log.close()
    assert summary.ended.startswith(ended) and summary.frames == 40 and summary.segments == 2
    lines = [json.loads(line) for line in (tmp_path / "events.jsonl").read_text().splitlines()]
    assert [(e["segment"], e["alarm"], e["change"]) for e in lines] == [(0, False, None),
                                                                      (1, True, "raised")]
    assert summary.first_alarm_s == 2.0 and len(summary.latencies_ms) == 2


# --- the command ------------------------------------------------------------------------------

@pytest.fixture
def small_backbone(monkeypatch, lite0):
    monkeypatch.setattr(backbones, "backbone_from_metadata", lambda meta, **kw: lite0)


def expected_prefix_probabilities(module, features):
    """Segment t's probability from the ordinary model run on segments 0..t, for every t."""
    return np.array([module.score_video(LoadedVideo("v", -1, features[..., :t + 1, :]))[-1]
                     for t in range(features.shape[-2])])


@pytest.mark.parametrize("mode", ["causal", "prefix"])
def test_monitor_a_file_prints_each_segment_and_writes_jsonl(checkpoint, video, lite0, mode,
                                                              small_backbone, tmp_path, capsys):
    log = tmp_path / "events.jsonl"
    assert main(["monitor", str(video), "--task", "mutex", "--ckpt", str(checkpoint),
                 "--jsonl", str(log), "--threshold", "0.01", "--mode", mode]) == 0
    out = capsys.readouterr().out.splitlines()
    records = [json.loads(line) for line in log.read_text().splitlines()]
    segments = [r for r in records if r["event"] == "segment"]
    assert len(segments) == 4 and records[-1]["event"] == "summary"
    assert sum(" segment " in line for line in out) == 4
    assert any(line.startswith("ALARM raised at 0.00 s") for line in out)
    assert records[-1]["frames"] == N_FRAMES and "end of stream" in out[-1]
    assert segments[-1]["end_s"] == pytest.approx(N_FRAMES / 8)
    # the online scores of the recorded video, each segment as it was emitted, against the
    # model on the offline cache's features: re-run on every prefix, and in its causal mode
    module, offline = load(checkpoint), lite0.extract_video(video)
    online = [s["probability"] for s in segments]
    np.testing.assert_allclose(online, expected_prefix_probabilities(module, offline), atol=1e-5)
    np.testing.assert_allclose(online, module.score_causal(LoadedVideo("v", -1, offline)),
                               atol=1e-5)


def test_the_alarm_is_chosen_on_validation_and_stored_in_the_checkpoint(checkpoint):
    from test_data import BACKBONE, ENCODER

    from timid.data import load_training_data

    module = load(checkpoint)
    alarm = module.alarm
    assert alarm["chosen_on"] == "validation" and (alarm["hysteresis"], alarm["fall"]) == (0.1, 2)
    # by hand: with rise 1 a video alarms iff its highest causal probability reaches the
    # threshold; the stored one has the best Youden's J on the 0.01 grid
    val = load_training_data("synth", "mutex", BACKBONE, ENCODER, checkpoint.parents[2], 0).val
    peaks = np.array([module.score_causal(item).max() for item in val])
    labels = np.array([item.label for item in val])

    def youden(threshold):
        fired = peaks >= threshold
        return fired[labels == 1].mean() - fired[labels == 0].mean()

    grid = np.round(np.arange(0.01, 1.0, 0.01), 2)
    assert youden(alarm["threshold"]) == pytest.approx(max(youden(t) for t in grid))
    assert alarm["videos"] == len(val) and 0 < alarm["threshold"] < 1


def test_the_monitor_uses_the_stored_alarm_unless_given_one(checkpoint):
    from timid.monitor.session import alarm_for

    module = load(checkpoint)
    alarm, notes = alarm_for(module)
    assert alarm.threshold == module.alarm["threshold"] and notes == ()
    assert alarm_for(module, threshold=0.9, fall=5)[0] == Alarm(0.9, 0.1, 1, 5)
    module.alarm = None  # a checkpoint written before alarms were stored
    alarm, notes = alarm_for(module)
    assert alarm == Alarm(0.5, 0.1, 1, 2) and "no alarm chosen on validation" in notes[0]


def test_monitor_raw_frames_on_stdin(checkpoint, video, small_backbone, monkeypatch, capsys):
    frames = decoded(video)
    raw = b"".join(cv2.cvtColor(f, cv2.COLOR_BGR2RGB).tobytes() for f in frames)
    monkeypatch.setattr("sys.stdin", type("Stdin", (), {"buffer": io.BytesIO(raw[:-10])})())
    height, width = frames[0].shape[:2]
    assert main(["monitor", "-", "--size", f"{width}x{height}", "--fps", "8",  # task: the ckpt's
                 "--ckpt", str(checkpoint), "--quiet"]) == 2
    summary = capsys.readouterr().out.splitlines()[-1]
    # the truncated last frame breaks the stream: 3 complete segments, the summary, exit 2
    assert "source broke: stdin: the stream ended inside a frame" in summary
    assert f"{N_FRAMES - 1} frames, 3 segments" in summary


def test_monitor_a_camera_index(checkpoint, video, small_backbone, monkeypatch, capsys):
    frames = decoded(video)
    monkeypatch.setattr(cv2, "VideoCapture", lambda index: FakeCapture(frames, fps=8.0))
    assert main(["monitor", "0", "--task", "mutex", "--ckpt", str(checkpoint)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert sum(" segment " in line for line in out) == 4
    assert out[-1].startswith(f"camera 0: end of stream; {N_FRAMES} frames, 4 segments")


def test_monitor_rejects_a_checkpoint_of_another_task(checkpoint, video, capsys):
    assert main(["monitor", str(video), "--task", "ordering", "--ckpt", str(checkpoint)]) == 2
    assert "trained for task 'mutex'" in capsys.readouterr().err
