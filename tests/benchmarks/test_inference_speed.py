"""Speed target: TIMID and PEL4VAD each score the whole default-profile test set in at most
1.2 s on 2 CPU cores (the paper's 0.02 min for TIMID on an RTX 5090); every other model that
reads cached features is timed beside them.

The test set is sized from the default profile (sim test executions times views, plus the
shifted-domain videos), with the default backbone's 2560-d features (EfficientNet-Lite0
appearance + motion) and 384-d MiniLM prompts. Each model is built by its own
``from_data`` with the default profile's settings, untrained (speed does not depend on the
weights); the LSTM auto-encoder gets a calibration as its validation epoch would give it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
import torch

from timid.benchmarks import PAPER_TEST_SET_SECONDS, record
from timid.data import TrainingData
from timid.engine import score_items
from timid.features.segments import num_segments
from timid.models import MODELS, get_model
from timid.profiles import get_profile

TARGET_SECONDS = 1.2
TARGET_MODELS = ("timid", "pel4vad")  # the targets; the others are shown beside them
FEATURE_DIM, TEXT_DIM = 2 * 1280, 384
FEATURE_MODELS = tuple(name for name in MODELS if get_model(name).inputs == "features")


@dataclass(frozen=True)
class InMemoryVideo:
    key: str
    label: int
    features: np.ndarray
    domain: str = "sim"
    segment_length: int = 16
    video_path: None = None
    task: str = "mutex"

    def load_features(self):
        return self.features

    def load_frame_labels(self):
        return np.zeros(self.features.shape[1] * self.segment_length, dtype=np.uint8)


def default_test_set() -> list[InMemoryVideo]:
    data = get_profile("default").dataset
    executions = data.layouts * data.plans_per_layout_task * len(data.tasks)
    videos = math.ceil(executions * data.test_fraction) * len(data.views) + \
        data.shifted_per_task * len(data.tasks)
    steps = num_segments(int(data.episode_seconds * data.fps))
    rng = np.random.default_rng(0)
    return [InMemoryVideo(f"v{i}", i % 2, rng.normal(size=(1, steps, FEATURE_DIM))
                          .astype(np.float32)) for i in range(videos)]


def untrained(model: str, items: list[InMemoryVideo]):
    """``model`` as its ``from_data`` builds it at the default profile, in eval mode."""
    cls = get_model(model)
    torch.manual_seed(0)
    data = TrainingData("default", "mutex", train=items[:8], val=[], tests={"sim": items},
                        prompts=np.random.default_rng(1).normal(size=(2, TEXT_DIM)).astype(np.float32))
    module = cls.from_data(data, cls.settings(get_profile("default")), MODELS[model].variants[0])
    if hasattr(module, "calibration"):
        module.calibration.copy_(torch.tensor([1.0, 0.5], dtype=torch.float64))
    return module.eval()


@pytest.fixture(scope="module")
def items():
    return default_test_set()


@pytest.mark.benchmark
@pytest.mark.parametrize("model", FEATURE_MODELS)
def test_default_test_set_inference_time(model, items):
    module = untrained(model, items)
    score_items(module, items[:2])  # warm-up
    _, seconds = min((score_items(module, items) for _ in range(3)), key=lambda r: r[1])
    print(f"\n{model}: {len(items)} videos x {items[0].features.shape[1]} segments: {seconds:.3f} s")
    record(f"inference_{model}", {
        "videos": len(items), "segments_per_video": items[0].features.shape[1],
        "seconds": seconds, "paper_timid_seconds": PAPER_TEST_SET_SECONDS,
        "over_paper_timid": seconds / PAPER_TEST_SET_SECONDS, "threads": torch.get_num_threads()})
    if model in TARGET_MODELS:
        assert seconds <= TARGET_SECONDS
