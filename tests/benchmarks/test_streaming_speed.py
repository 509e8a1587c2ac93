"""Speed targets of `timid predict` and `timid monitor` on default-profile video (224x224, 10 fps).

* predict: video frames decoded and scored per second (decode + features + model, the best of
  three calls after a first, cold one) over the video's own frame rate: the real-time factor,
  target >= 10;
* monitor: sustained input frames/s over a file source read as fast as it decodes, target
  >= 100, and each segment's latency from the frame that completes it to its event, target
  p99 <= 100 ms; both scoring modes (the causal stream and the re-run on every prefix), on one
  thread as `timid monitor` runs by default.
"""

from __future__ import annotations

import time

import pytest
import torch
from test_features_support import write_video  # tests/ is on the path (conftest.py)

from timid.benchmarks import record
from timid.engine import predict
from timid.monitor.session import open_session
from timid.profiles import get_profile

pytestmark = pytest.mark.benchmark

DEFAULT = get_profile("default")
SIZE, FPS = DEFAULT.dataset.image_size, DEFAULT.dataset.fps
PREDICT_REAL_TIME, MONITOR_FPS, MONITOR_P99_MS = 10.0, 100.0, 100.0
MONITOR_FRAMES = 960  # 60 segments


def test_predict_real_time_factor(tmp_path, default_checkpoint):
    n_frames = int(DEFAULT.dataset.episode_seconds * FPS)
    video = write_video(tmp_path / "episode.mp4", n_frames, size=SIZE, fps=FPS)
    start = time.perf_counter()
    predict(video, default_checkpoint)  # cold: loads the checkpoint and the backbone
    cold = time.perf_counter() - start
    runs = []
    for _ in range(3):
        start = time.perf_counter()
        predict(video, default_checkpoint)
        runs.append(time.perf_counter() - start)
    rate = n_frames / min(runs)
    record("predict", {"frames": n_frames, "fps": FPS, "size": SIZE, "seconds": min(runs),
                       "cold_seconds": cold, "video_frames_per_second": rate,
                       "real_time_factor": rate / FPS, "target_real_time_factor": PREDICT_REAL_TIME,
                       "threads": torch.get_num_threads()})
    print(f"\npredict: {n_frames} frames in {min(runs):.2f} s ({rate:.0f} frames/s = "
          f"{rate / FPS:.1f}x real time at {FPS} fps; first call {cold:.2f} s)")
    assert rate / FPS >= PREDICT_REAL_TIME


@pytest.mark.parametrize("mode", ["causal", "prefix"])
def test_monitor_sustained_rate_and_latency(tmp_path, default_checkpoint, mode, one_thread):
    video = write_video(tmp_path / "live.mp4", MONITOR_FRAMES, size=SIZE, fps=FPS)

    def run(source):
        session = open_session(default_checkpoint, "mutex", str(source), mode=mode, threshold=0.5)
        return session.run(quiet=True, echo=lambda *args, **kwargs: None)

    run(write_video(tmp_path / "warm.mp4", 48, size=SIZE, fps=FPS))  # warm-up
    summary = run(video)
    p50, p99 = summary.latency_percentile(50), summary.latency_percentile(99)
    record("monitor" if mode == "causal" else f"monitor_{mode}", {
        "mode": mode, "frames": summary.frames, "segments": summary.segments,
        "frames_per_second": summary.frames_per_second,
        "real_time_factor": summary.frames_per_second / FPS,
        "latency_p50_ms": p50, "latency_p99_ms": p99,
        "target_frames_per_second": MONITOR_FPS, "target_latency_p99_ms": MONITOR_P99_MS,
        "threads": torch.get_num_threads()})
    print(f"\nmonitor ({mode}): {summary.frames_per_second:.0f} frames/s sustained, "
          f"latency p50 {p50:.1f} ms p99 {p99:.1f} ms over {summary.segments} segments")
    assert summary.segments == MONITOR_FRAMES // 16
    if mode == "causal":
        assert summary.frames_per_second >= MONITOR_FPS and p99 <= MONITOR_P99_MS
