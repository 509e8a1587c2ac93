"""The feature stage's settings: a profile's ``features`` section (no torch here: the CLI reads it)."""

from __future__ import annotations

from dataclasses import dataclass

from timid.features.segments import SEGMENT_LENGTH

PRECISIONS = ("fp32", "bf16")  # feature extraction: float32, or bfloat16 autocast


@dataclass(frozen=True)
class FeatureConfig:
    """Feature extraction (:mod:`timid.features`): which backbone reads the videos and how."""

    backbone: str = "efficientnet_lite0"
    weights: str | None = None
    prompt_encoder: str = "minilm"
    segment_length: int = SEGMENT_LENGTH
    frames_per_segment: int = 4
    input_size: int = 224
    crops: int = 1
    batch_size: int = 64  # frames per forward pass
    precision: str = "fp32"  # or "bf16": autocast, ~1.4x faster on CPUs with AVX512-BF16/AMX
