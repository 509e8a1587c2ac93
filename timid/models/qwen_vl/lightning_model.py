"""Qwen2.5-VL as a plug-in model (``qwen2_5_vl``): zero-shot, or LoRA-fine-tuned on video labels.

It reads frames (``inputs = "frames"``: the loaders give video items, which
carry their video file) and scores each segment with
:class:`~.torch_model.SegmentScorer`; a segment's mistake probability is
``sigmoid(l("Yes") - l("No"))``. Two variants (the paper's two rows):

* ``zero_shot`` (learning type ``"zero_shot"``): the engine saves it as built;
  nothing trains (the paper's "Qwen 2.5").
* ``finetuned`` (learning type ``"weak"``): LoRA adapters
  (:func:`~.torch_model.with_lora`) trained with video labels only, in the same
  conditions as TIMID: each training video's segment logits are pooled by
  TIMID's MIL rule (:func:`timid.models.timid.loss.mil_pool`: max for a normal
  video, top-k mean for a mistake one) into a BCE-with-logits; AdamW on the
  adapters. Validation logs the same loss as ``val/bce``, which chooses the
  checkpoint (the paper's "Qwen 2.5 (ft)").

A checkpoint holds the settings (with the weights' folder or hub id) and only
the adapters (none for zero-shot): the base model is read again from the
weights when it is loaded, so a 7B checkpoint stays small. Scoring runs on the
GPU when there is one (the engine loads checkpoints on the CPU).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from torch.nn import functional as F

from timid.data import TrainingData
from timid.errors import TimidError
from timid.features.video import SegmentReader
from timid.models.base import VAL_BCE, MistakeModel, settings_dict
from timid.models.qwen_vl.config import VARIANTS, QwenVLConfig
from timid.models.qwen_vl.torch_model import SegmentScorer, load_qwen, unavailable_reason, with_lora
from timid.models.timid.loss import mil_pool
from timid.specs import get_task


class QwenVLModule(MistakeModel):
    """Qwen2.5-VL scoring segments from their frames; LoRA adapters in the ``finetuned`` variant."""

    name = "qwen2_5_vl"
    learning_type = "zero_shot"
    inputs = "frames"

    def __init__(self, settings: QwenVLConfig | dict | None = None, task: str = "",
                 dataset: str = "", variant: str = VARIANTS[0],
                 feature_meta: dict[str, Any] | None = None) -> None:
        super().__init__()
        if variant not in VARIANTS:
            raise ValueError(f"unknown variant {variant!r} (choose from: {', '.join(VARIANTS)})")
        settings = settings_dict(QwenVLConfig, settings)
        self.save_hyperparameters()
        self.options = QwenVLConfig(**settings)
        spec = get_task(task)
        parts = load_qwen(self.options)
        if variant == "finetuned":  # adapters train (LoRA dropout on); the base stays frozen
            parts = parts._replace(model=with_lora(parts.model, self.options).train())
        self.scorer = SegmentScorer(parts, spec.prompt, spec.mistake_prompt)
        self.strict_loading = False  # checkpoints hold the adapters only

    @classmethod
    def variant_learning_type(cls, variant: str) -> str:
        return "weak" if variant == "finetuned" else "zero_shot"

    @classmethod
    def unavailable(cls, settings: QwenVLConfig) -> str | None:
        return unavailable_reason(settings.weights)

    @classmethod
    def settings(cls, profile) -> QwenVLConfig:
        return profile.qwen_vl

    @classmethod
    def from_data(cls, data: TrainingData, settings: QwenVLConfig, variant: str) -> QwenVLModule:
        return cls(settings, task=data.task, dataset=data.dataset, variant=variant,
                   feature_meta=data.feature_meta)

    def trainer_arguments(self) -> dict[str, Any]:
        # CUDA has no deterministic kernel for some of Qwen's ops: warn instead of failing.
        return {"max_epochs": self.options.epochs, "deterministic": "warn"}

    def checkpoint_monitor(self) -> tuple[str, str]:
        return VAL_BCE, "min"

    def state_dict(self, *args, **kwargs) -> dict[str, Any]:
        """Only the trained parameters (LoRA adapters); the base model comes from its weights."""
        trained = {name for name, p in self.named_parameters() if p.requires_grad}
        return {k: v for k, v in super().state_dict(*args, **kwargs).items() if k in trained}

    def load_state_dict(self, state_dict, strict: bool = True, assign: bool = False):
        """Load the adapters; only a missing trained parameter counts as missing."""
        keys = super().load_state_dict(state_dict, strict=False, assign=assign)
        trained = {name for name, p in self.named_parameters() if p.requires_grad}
        keys.missing_keys[:] = [k for k in keys.missing_keys if k in trained]
        if strict and (keys.missing_keys or keys.unexpected_keys):
            raise RuntimeError(f"{self.name} checkpoint: missing {keys.missing_keys}, "
                               f"unexpected {keys.unexpected_keys}")
        return keys

    def segments(self, item) -> list[np.ndarray]:
        """The sampled ``(F, H, W, 3)`` RGB frames of each segment of the item's video."""
        if item.video_path is None:
            raise TimidError(f"video {item.key}: no video file to read frames from (the "
                             f"{self.name} model reads frames, not features)")
        reader = SegmentReader(item.video_path, self.options.frames_per_segment,
                               item.segment_length, size=self.options.frame_size)
        return list(reader)

    def segment_logits(self, item) -> torch.Tensor:
        """``l("Yes") - l("No")`` of every segment ``(T,)``, in batches of ``segment_batch``."""
        frames, size = self.segments(item), self.options.segment_batch
        return torch.cat([self.scorer(frames[i:i + size]) for i in range(0, len(frames), size)])

    def video_loss(self, item) -> torch.Tensor:
        """BCE-with-logits of the MIL-pooled segment logits against the video label."""
        logits = self.segment_logits(item)[None]
        label = torch.tensor([item.label], device=logits.device)
        pooled = mil_pool(logits, torch.tensor([logits.shape[1]], device=logits.device), label)
        return F.binary_cross_entropy_with_logits(pooled, label.float())

    def training_step(self, batch: dict[str, Any], batch_idx: int) -> torch.Tensor:
        loss = torch.stack([self.video_loss(item) for item in batch["items"]]).mean()
        return self.log_losses({"loss": loss}, len(batch["items"]))

    def validation_step(self, batch: dict[str, Any], batch_idx: int) -> None:
        (item,) = batch["items"]
        self.log(VAL_BCE, self.video_loss(item), on_epoch=True, batch_size=1, prog_bar=True)

    def configure_optimizers(self):
        return torch.optim.AdamW([p for p in self.parameters() if p.requires_grad],
                                 lr=self.options.lr)

    @torch.no_grad()
    def score_video(self, item) -> np.ndarray:
        """Mistake probability of each segment ``(T,)`` of the item's video."""
        if torch.cuda.is_available() and self.device.type == "cpu":
            self.to("cuda")
        self.eval()
        return torch.sigmoid(self.segment_logits(item)).cpu().numpy()
