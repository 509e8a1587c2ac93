"""TIMID trained on normal videos only: pseudo-mistakes synthesised from them are its mistakes.

``learning_type = "one_class"``: the engine gives it the normal training videos only.
Every training batch of ``B`` normal videos is doubled with a pseudo-mistake of each
(:mod:`.synthesis`; the variant says which kinds), labelled 1, and TIMID's own loss
(MIL BCE + contrastive, :mod:`timid.models.timid.loss`) is applied to the ``2B``
videos with their prompts. The network, scoring and checkpoint are TIMID's
(:class:`~timid.models.timid.lightning_model.TIMIDModule`). No validation runs: the
validation split holds real mistake videos, which a normal-only model must not use
to choose its checkpoint, so the last epoch is kept.
"""

from __future__ import annotations

from typing import Any

import torch

from timid.models.timid.lightning_model import TIMIDModule
from timid.models.timid_pseudo.config import KINDS
from timid.models.timid_pseudo.synthesis import pseudo_mistakes


class PseudoMistakeModule(TIMIDModule):
    """TIMID learning from normal videos and the pseudo-mistakes made from them."""

    name = "timid_pseudo"
    learning_type = "one_class"

    @classmethod
    def network_variant(cls, variant: str) -> str:
        """TIMID's full network for every variant (a variant picks the synthesis)."""
        return "full"

    @property
    def kinds(self) -> tuple[str, ...]:
        return KINDS[self.hparams.variant]

    def trainer_arguments(self) -> dict[str, Any]:
        return {"max_epochs": self.recipe.epochs, "limit_val_batches": 0}

    def checkpoint_monitor(self) -> None:
        return None

    def training_step(self, batch: dict[str, Any], batch_idx: int) -> torch.Tensor:
        features, lengths, tasks = batch["features"], batch["lengths"], batch.get("tasks")
        fake = pseudo_mistakes(features, lengths, self.kinds)
        features, lengths = torch.cat([features, fake]), torch.cat([lengths, lengths])
        labels = torch.cat([torch.zeros_like(batch["labels"]), torch.ones_like(batch["labels"])])
        prompts = self.prompts_for(None if tasks is None else tasks + tasks)
        out = self(features, lengths, prompts)
        return self.log_losses(self.criterion(out.logits, out.features, lengths, labels), len(labels))
