"""Speed of the default backbone and of the default profile's extraction (run with -m benchmark).

Two rates are reported: *backbone frames/s* (images through EfficientNet-Lite0: the
default samples 4 of every 16 frames) and *video frames/s* (decoded frames of the
video, the rate at which footage is turned into features). The target of >= 60
frames/s is checked on backbone frames, the stricter of the two. Recorded beside
them: the FLOPs the backbone does per second (FLOPs of one frame counted by
PyTorch's FLOP counter) over the matrix-multiply throughput measured in the same
run at the same precision: the share of the machine's ceiling the backbone reaches.
"""

from __future__ import annotations

import sys
import time
from dataclasses import replace
from pathlib import Path

import pytest
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from test_features_support import make_dataset, write_video  # noqa: E402

from timid.benchmarks import frame_flops, matmul_flops, record  # noqa: E402
from timid.features.allocator import keep_freed_memory  # noqa: E402
from timid.features.cache import backbone_for, extract_dataset  # noqa: E402
from timid.profiles import get_profile  # noqa: E402

pytestmark = pytest.mark.benchmark

DEFAULT = get_profile("default")


@pytest.mark.parametrize("precision", ["bf16", "fp32"])
def test_default_backbone_frames_per_second(tmp_path, precision):
    config = DEFAULT.features
    video = write_video(tmp_path / "v.mp4", 384, size=DEFAULT.dataset.image_size, fps=16)
    keep_freed_memory()  # as extract_dataset does on every rank
    backbone = backbone_for(replace(config, precision=precision))
    backbone.extract_video(video)  # warm-up: oneDNN builds its kernels for these shapes
    repeats = 3
    start, cpu_start = time.perf_counter(), time.process_time()
    for _ in range(repeats):
        features = backbone.extract_video(video)
    seconds = (time.perf_counter() - start) / repeats
    cpu_seconds = (time.process_time() - cpu_start) / repeats / torch.get_num_threads()
    cnn = features.shape[0] * config.frames_per_segment / seconds
    per_cpu = features.shape[0] * config.frames_per_segment / cpu_seconds
    flops = frame_flops(backbone)
    achieved, ceiling = cnn * flops, matmul_flops(precision)
    record(f"backbone_{precision}", {
        "input_size": config.input_size, "frames_per_segment": config.frames_per_segment,
        "backbone_frames_per_second": cnn, "video_frames_per_second": 384 / seconds,
        "backbone_frames_per_cpu_second_per_thread": per_cpu,
        "frame_gflop": flops / 1e9, "achieved_gflops": achieved / 1e9,
        "matmul_ceiling_gflops": ceiling / 1e9, "share_of_ceiling": achieved / ceiling,
        "target_share": 0.5, "threads": torch.get_num_threads()})
    # the CPU-time rate is what an idle machine would give when other jobs share the cores
    print(f"\n{precision}: {config.input_size}px, {config.frames_per_segment} of 16 frames: "
          f"{cnn:.1f} backbone frames/s, {384 / seconds:.1f} video frames/s "
          f"(per CPU time / {torch.get_num_threads()} threads: "
          f"{per_cpu:.1f} backbone frames/s); "
          f"{achieved / 1e9:.1f} GFLOP/s = {achieved / ceiling:.0%} of the measured matmul "
          f"{ceiling / 1e9:.1f} GFLOP/s")
    if precision == config.precision:
        assert cnn >= 60


def test_default_profile_extraction_fits_in_ten_minutes(tmp_path):
    """Extrapolated from 6 full-length default videos: fixed start-up + per-video time x videos."""
    data = DEFAULT.dataset
    n_frames = int(data.episode_seconds * data.fps)
    executions = data.layouts * data.plans_per_layout_task * len(data.tasks)
    videos = executions * len(data.views) + data.shifted_per_task * len(data.tasks)
    make_dataset(tmp_path, episodes=2, n_frames=n_frames, views=data.views, size=data.image_size)
    summary = extract_dataset("unit", DEFAULT.features, root=tmp_path, progress=False)
    per_video = summary["video_seconds"] / len(summary["extracted"])
    total = summary["seconds"] - summary["video_seconds"] + per_video * videos
    print(f"\n{len(summary['extracted'])} videos of {n_frames} frames in "
          f"{summary['seconds']:.1f} s ({summary['video_frames_per_second']:.0f} video frames/s); "
          f"{per_video:.2f} s per video; {videos} videos -> {total / 60:.1f} min")
    assert total <= 600


def test_where_the_backbone_time_goes():
    """The account of the ceiling share: the time and FLOP shares of the backbone's parts.

    Convolutions are told apart by their weights' shape: a depthwise one has one input
    channel per group (``(C, 1, k, k)``); everything that is not a convolution (clamps,
    padding copies, additions, pooling) is element-wise work on whole activations.
    """
    from torch.profiler import ProfilerActivity, profile

    backbone = backbone_for(DEFAULT.features)
    size = DEFAULT.features.input_size
    frames = torch.rand(DEFAULT.features.batch_size, 3, size, size)
    if backbone.channels_last:
        frames = frames.contiguous(memory_format=torch.channels_last)
    with torch.inference_mode():
        backbone.embed_frames(frames)  # warm-up
        with profile(activities=[ProfilerActivity.CPU], record_shapes=True) as prof:
            backbone.embed_frames(frames)
    leaf = [e for e in prof.key_averages(group_by_input_shape=True)
            if e.key not in ("aten::conv2d", "aten::convolution", "aten::_convolution")]
    total = sum(e.self_cpu_time_total for e in leaf)

    def is_depthwise(event) -> bool:
        weight = event.input_shapes[1] if len(event.input_shapes) > 1 else []
        return len(weight) == 4 and weight[1] == 1 and weight[0] > 1

    convolutions = [e for e in leaf if "convolution" in e.key]
    depthwise = sum(e.self_cpu_time_total for e in convolutions if is_depthwise(e))
    dense = sum(e.self_cpu_time_total for e in convolutions) - depthwise
    flops = {"depthwise": 0, "dense": 0}

    def count(module, inputs, output):
        kind = "depthwise" if module.groups > 1 and module.groups == module.in_channels else "dense"
        flops[kind] += 2 * output.numel() * module.in_channels // module.groups * \
            module.kernel_size[0] * module.kernel_size[1]

    hooks = [m.register_forward_hook(count) for m in backbone.model.modules()
             if isinstance(m, torch.nn.Conv2d)]
    with torch.inference_mode():
        backbone.embed_frames(frames[:1])
    for hook in hooks:
        hook.remove()
    figures = {"depthwise_time_share": depthwise / total, "dense_conv_time_share": dense / total,
               "elementwise_time_share": 1 - (depthwise + dense) / total,
               "depthwise_flop_share": flops["depthwise"] / sum(flops.values()),
               "batch": DEFAULT.features.batch_size, "input_size": size,
               "threads": torch.get_num_threads()}
    record("backbone_time", figures)
    print("\n" + ", ".join(f"{k} {v:.2f}" for k, v in figures.items()))
    assert 0 < figures["depthwise_flop_share"] < 1 and 0 <= figures["elementwise_time_share"] < 1
