"""Video items as Lightning data: padded batches of features, or the items themselves.

Training samples one random crop per video per epoch and, when a video has more than
``max_seqlen`` segments, averages them into ``max_seqlen`` uniform bins (all the content is
kept, so the video label stays true); evaluation sees every crop at full length (each model
fuses its crops itself). Loaders of a ``"frames"`` model give the items themselves.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import lightning as L
import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset

from timid.errors import TimidError

if TYPE_CHECKING:
    from timid.data.sources import TrainingData


def uniform_bins(features: np.ndarray, bins: int | None) -> np.ndarray:
    """Average ``(T, D)`` features into ``bins`` uniform bins along T (when T > bins)."""
    steps = features.shape[0]
    if bins is None or steps <= bins:
        return features
    edges = np.linspace(0, steps, bins + 1).round().astype(int)
    return np.stack([features[a:b].mean(0) for a, b in zip(edges[:-1], edges[1:])])


#: Bytes of features a :class:`FeatureDataset` keeps after their first read (so the epochs
#: after the first read no file while the videos fit; larger splits read the rest each time).
KEPT_FEATURE_BYTES = 1 << 30


class FeatureDataset(Dataset):
    """Training: one random crop per video, at most ``max_seqlen`` steps; eval: all crops."""

    def __init__(self, items: list, training: bool, max_seqlen: int | None,
                 dim: int | None = None) -> None:
        self.items, self.training, self.max_seqlen, self.dim = items, training, max_seqlen, dim
        self.kept: dict[int, np.ndarray] = {}
        self.kept_bytes = 0

    def __len__(self) -> int:
        return len(self.items)

    def __getitem__(self, index: int) -> dict[str, Any]:
        item = self.items[index]
        features = self.features(index)
        if self.training:
            crop = int(torch.randint(features.shape[0], ()).item())
            features = uniform_bins(features[crop], self.max_seqlen)
        return {"features": torch.tensor(features),  # a copy: the kept array stays as read
                "label": item.label, "key": item.key, "task": item.task}

    def features(self, index: int) -> np.ndarray:
        """The checked ``(C, T, D)`` features of video ``index``, kept after the first read
        while :data:`KEPT_FEATURE_BYTES` allow."""
        if index in self.kept:
            return self.kept[index]
        item = self.items[index]
        features = item.load_features()
        if self.dim is not None and features.shape[-1] != self.dim:
            raise TimidError(f"{getattr(item, 'feature_file', f'video {item.key}')}: feature "
                             f"dimension {features.shape[-1]}, expected {self.dim}")
        if self.kept_bytes + features.nbytes <= KEPT_FEATURE_BYTES:
            self.kept[index] = features
            self.kept_bytes += features.nbytes
        return features


def collate_padded(batch: list[dict[str, Any]]) -> dict[str, Any]:
    """Pad ``(T_i, D)`` features to ``(B, max T, D)`` with explicit lengths."""
    lengths = torch.tensor([b["features"].shape[0] for b in batch])
    features = torch.nn.utils.rnn.pad_sequence([b["features"] for b in batch], batch_first=True)
    return {"features": features, "lengths": lengths,
            "labels": torch.tensor([b["label"] for b in batch]),
            "keys": [b["key"] for b in batch], "tasks": [b["task"] for b in batch]}


def collate_video(batch: list[dict[str, Any]]) -> dict[str, Any]:
    """One evaluation video: its crops ``(C, T, D)`` as the batch."""
    (video,) = batch
    crops, steps, _ = video["features"].shape
    return {"features": video["features"], "lengths": torch.full((crops,), steps),
            "labels": torch.tensor([video["label"]]), "keys": [video["key"]],
            "tasks": [video["task"]]}


def collate_items(batch: list) -> dict[str, Any]:
    """A batch of video items as they are (for models that read frames themselves)."""
    return {"items": list(batch), "labels": torch.tensor([item.label for item in batch]),
            "keys": [item.key for item in batch], "tasks": [item.task for item in batch]}


class VideoDataModule(L.LightningDataModule):
    """Train, val and test loaders of one :class:`TrainingData`, in the form a model reads.

    ``inputs="features"``: training gives padded batches (``features``, ``lengths``,
    ``labels``, ``keys``), evaluation one video of C crops per batch;
    ``inputs="frames"``: every loader gives lists of video items (``items``, ``labels``, ``keys``).
    """

    def __init__(self, data: TrainingData, batch_size: int, max_seqlen: int | None = None,
                 dim: int | None = None, inputs: str = "features") -> None:
        super().__init__()
        if inputs not in ("features", "frames"):
            raise ValueError(f"inputs must be 'features' or 'frames', got {inputs!r}")
        self.data, self.batch_size, self.max_seqlen, self.dim = data, batch_size, max_seqlen, dim
        self.inputs = inputs

    def train_dataloader(self) -> DataLoader:
        if self.inputs == "frames":
            return DataLoader(self.data.train, batch_size=self.batch_size, shuffle=True,
                              collate_fn=collate_items)
        dataset = FeatureDataset(self.data.train, True, self.max_seqlen, self.dim)
        return DataLoader(dataset, batch_size=self.batch_size, shuffle=True,
                          collate_fn=collate_padded)

    def val_dataloader(self) -> DataLoader:
        return self._eval_loader(self.data.val)

    def test_dataloader(self) -> list[DataLoader]:
        return [self._eval_loader(items) for items in self.data.tests.values()]

    def transfer_batch_to_device(self, batch: Any, device: torch.device, dataloader_idx: int) -> Any:
        """A ``"frames"`` batch holds video items, which Lightning cannot move (frozen
        dataclasses): it stays on the CPU and the model moves what it reads from them."""
        if self.inputs == "frames":
            return batch
        return super().transfer_batch_to_device(batch, device, dataloader_idx)

    def _eval_loader(self, items: list) -> DataLoader:
        if self.inputs == "frames":
            return DataLoader(items, batch_size=1, collate_fn=collate_items)
        return DataLoader(FeatureDataset(items, False, self.max_seqlen, self.dim), batch_size=1,
                          collate_fn=collate_video)
