"""Speed target: TIMID scores the whole default-profile test set in at most 1.2 s on 2 CPU cores.

The test set is sized from the default profile (sim test executions times views, plus the
shifted-domain videos), with the default backbone's 2560-d features (EfficientNet-Lite0 appearance + motion) and
384-d MiniLM prompts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
import torch

from timid.benchmarks import PAPER_TEST_SET_SECONDS, record
from timid.engine import score_items
from timid.features.segments import num_segments
from timid.models.timid.config import TIMIDConfig
from timid.models.timid.lightning_model import TIMIDModule
from timid.profiles import get_profile

TARGET_SECONDS = 1.2
FEATURE_DIM, TEXT_DIM = 2 * 1280, 384


@dataclass(frozen=True)
class InMemoryVideo:
    key: str
    label: int
    features: np.ndarray
    domain: str = "sim"
    segment_length: int = 16
    video_path: None = None

    def load_features(self):
        return self.features

    def load_frame_labels(self):
        return np.zeros(self.features.shape[1] * self.segment_length, dtype=np.uint8)


def default_test_set():
    data, train = get_profile("default").dataset, get_profile("default").train
    executions = data.layouts * data.plans_per_layout_task * len(data.tasks)
    videos = math.ceil(executions * data.test_fraction) * len(data.views) + \
        data.shifted_per_task * len(data.tasks)
    steps = num_segments(int(data.episode_seconds * data.fps))
    rng = np.random.default_rng(0)
    return train, [InMemoryVideo(f"v{i}", i % 2, rng.normal(size=(1, steps, FEATURE_DIM))
                                 .astype(np.float32)) for i in range(videos)]


@pytest.mark.benchmark
def test_default_test_set_inference_time():
    config, items = default_test_set()
    network = TIMIDConfig(FEATURE_DIM, TEXT_DIM, hidden_dim=config.hidden_dim,
                          out_dim=config.out_dim, heads=config.heads)
    module = TIMIDModule(network, task="mutex",
                         prompts=np.zeros((2, TEXT_DIM), dtype=np.float32)).eval()
    score_items(module, items[:2])  # warm-up
    _, seconds = min((score_items(module, items) for _ in range(3)), key=lambda r: r[1])
    print(f"\n{len(items)} videos x {items[0].features.shape[1]} segments: {seconds:.3f} s")
    record("inference", {"videos": len(items), "segments_per_video": items[0].features.shape[1],
                         "timid_seconds": seconds, "paper_timid_seconds": PAPER_TEST_SET_SECONDS,
                         "timid_over_paper": seconds / PAPER_TEST_SET_SECONDS,
                         "threads": torch.get_num_threads()})
    assert seconds <= TARGET_SECONDS
