"""Learned perception: the task's propositions read from the pixels, by probes fitted on train.

The ``propositions`` backbone puts a perception layer between EfficientNet-Lite0's 5 x 5 grid
(:class:`~timid.features.backbones.EfficientNetLite0GridBackbone`) and the models: per
proposition of the dataset's traces (:func:`head_propositions`: the trace backbone's five for
the multi-robot tasks, the arm's own for the arm) a logistic regression on the standardised
grid vector of a segment, fitted on the **train split's** segments of every simulated task of a
dataset with the trace's truth (a proposition holds in a segment when it holds in at least
half its frames). What it is fitted with is the scene's state, which a simulator gives for
every frame, never the mistake labels: the models still learn the mistake from video labels
alone. A conjunction whose atoms are probed (``lion&ball``, robots at both at once) has no
probe of its own: it is read as the product of its atoms' probabilities
(:func:`~timid.features.trace.conjoined`), the better read-out on the validation split
(``book/tables/features_default.csv``: AP 0.97 against 0.93 by its own probe on mutex, 0.95
against 0.88 on ordering). A segment's vector is
the probabilities ``p`` embedded as the trace backbone embeds its shares, ``x = p W``
(:func:`timid.features.trace.embedding`, no added noise: the probes' errors are the noise), so
the ``trace`` backbone (perfect perception) and this one differ only in who says what holds.

The fitted head (:func:`fit_head`) is the backbone's weights file (``.npz``), written once a
dataset under ``features/<dataset>/perception/``; it records the grid backbone's metadata,
so features extracted with another grid are refused. Extraction reads the grid backbone's
cached features of a video when they are sound (:func:`timid.features.format.check_feature_entry`)
instead of decoding the video again; a video without them, and ``timid predict``, run the
grid network and then the head.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import torch

from timid import paths
from timid.errors import TimidError
from timid.features.backbones import EfficientNetLite0GridBackbone
from timid.features.format import check_feature_entry
from timid.features.segments import SEGMENT_LENGTH
from timid.features.trace import DIM, PROPOSITIONS, conjoined, embedding, proposition_shares
from timid.io import atomic_path, read_json

BASE = "efficientnet_lite0_grid"  # the backbone the probes read
PROBE_C = 1.0  # inverse L2 strength of each probe, on standardised features
HEAD_FILE = f"{BASE}-propositions.npz"


def head_path(dataset: str, root=None) -> Path:
    """Where a dataset's fitted head lives (``features/<dataset>/perception/``), absolute: the
    features' metadata and the checkpoints name it, to be found from any working folder."""
    return (paths.dataset_features_dir(dataset, root) / "perception" / HEAD_FILE).absolute()


def segments_digest(x: np.ndarray, y: np.ndarray) -> str:
    """sha256 of the train segments a head is fitted on (a head fitted on others is stale)."""
    return hashlib.sha256(x.tobytes() + y.tobytes()).hexdigest()


def _head_is_current(path: Path, digest: str) -> bool:
    """Whether ``path`` is a head of this format fitted on the train segments of ``digest``."""
    try:
        return load_head(path)[1].get("train_sha256") == digest
    except TimidError:
        return False


def head_propositions(frames) -> tuple[str, ...]:
    """What a head probes, from the train traces' per-frame propositions: the trace backbone's
    :data:`~timid.features.trace.PROPOSITIONS` for the multi-robot tasks (conjunctions
    included), else every proposition the frames name (the arm's), sorted."""
    seen = set().union(*map(set, frames))
    return PROPOSITIONS if seen & {"lion", "ball"} else tuple(sorted(seen))


def probed(names) -> tuple[str, ...]:
    """Which of ``names`` the head fits a probe for: all but the
    :func:`~timid.features.trace.conjoined` ones, which the head reads as their atoms' product."""
    products = conjoined(names)
    return tuple(name for name in names if name not in products)


def train_segments(dataset: str, base_request: dict[str, Any], root=None):
    """``(X, Y, names)``: the grid features (crops averaged) of every view of every simulated
    train execution of ``dataset``, which of ``names`` (:func:`head_propositions`) hold in
    each segment (0/1), and the names."""
    from timid.manifest import load_manifest

    episodes = load_manifest(dataset, root).select(split="train", domain="sim")
    if not episodes:
        raise TimidError(f"dataset {dataset!r}: no simulated train execution to fit the "
                         "perception probes on")
    traces = {}
    for episode in episodes:
        trace = paths.trace_path(dataset, episode.id, root)
        try:
            traces[episode.id] = read_json(trace)["propositions"]
        except (FileNotFoundError, KeyError, TypeError):
            raise TimidError(f"{trace}: no per-frame 'propositions' to fit the perception "
                             "probes with") from None
    names = head_propositions(frame for frames in traces.values() for frame in frames)
    features, truth = [], []
    for episode in episodes:
        shares = proposition_shares(traces[episode.id], SEGMENT_LENGTH, names)
        for view in episode.views:
            path = paths.feature_path(dataset, BASE, episode.id, view, root)
            features.append(check_feature_entry(path, base_request, episode.n_frames).mean(axis=0))
            truth.append((shares >= 0.5).astype(np.uint8))
    return np.concatenate(features).astype(np.float64), np.concatenate(truth), names


def fit_head(dataset: str, base_request: dict[str, Any], segments, out: str | os.PathLike) -> Path:
    """Fit one probe per :func:`probed` proposition on ``segments`` (:func:`train_segments` of
    ``dataset``) and write the head to ``out``.

    A proposition that never (or always) holds in the train split gets a constant: its share
    there. Deterministic (lbfgs): the same features give the same file.
    """
    from sklearn.linear_model import LogisticRegression

    x, y, names = segments
    fitted = probed(names)
    mean, scale = x.mean(axis=0), x.std(axis=0)
    scale[scale == 0] = 1.0
    z = (x - mean) / scale
    coef = np.zeros((len(fitted), x.shape[1]))
    intercept = np.zeros(len(fitted))
    for i, column in enumerate(map(names.index, fitted)):
        share = y[:, column].mean()
        if share in (0.0, 1.0):
            intercept[i] = 30.0 if share else -30.0  # a sigmoid of exactly 1 or 0
            continue
        probe = LogisticRegression(C=PROBE_C, max_iter=3000).fit(z, y[:, column])
        coef[i], intercept[i] = probe.coef_[0], probe.intercept_[0]
    # standardisation folded into the probes: w' = w / scale, b' = b - w' . mean
    weight = coef / scale
    bias = intercept - weight @ mean
    meta = {"base": base_request, "dataset": dataset, "segments": int(len(x)),
            "propositions": list(names), "probed": list(fitted),
            "train_sha256": segments_digest(x, y),
            "positives": {name: int(y[:, i].sum()) for i, name in enumerate(names)}}
    out = Path(out)
    with atomic_path(out) as part:
        with open(part, "wb") as handle:
            np.savez(handle, weight=weight.astype(np.float32), bias=bias.astype(np.float32),
                     meta=np.array(json.dumps(meta, sort_keys=True)))
    return out


def load_head(path: str | os.PathLike) -> tuple[torch.nn.Linear, dict[str, Any]]:
    """The probes of a head file as one linear layer (``grid -> logits`` of the ``probed``
    propositions) and its metadata."""
    try:
        with np.load(path, allow_pickle=False) as data:
            weight, bias, meta = data["weight"], data["bias"], json.loads(str(data["meta"]))
    except (OSError, KeyError, ValueError) as err:
        raise TimidError(f"{path}: not a fitted propositions head ({err})") from None
    names = meta.get("propositions", ())
    if meta.get("probed") != list(probed(names)):
        raise TimidError(f"{path}: a head that probes {meta.get('probed', names)}, not "
                         f"{list(probed(names))} (fitted by an older version: extract again)")
    expected = (len(meta["probed"]), EfficientNetLite0GridBackbone.frame_dim)
    if weight.shape != expected or bias.shape != expected[:1]:
        raise TimidError(f"{path}: probes of shape {weight.shape}, expected {expected}")
    probes = torch.nn.Linear(weight.shape[1], weight.shape[0])
    with torch.no_grad():
        probes.weight.copy_(torch.from_numpy(weight))
        probes.bias.copy_(torch.from_numpy(bias))
    return probes, meta


class _Head(torch.nn.Module):
    """Grid segment vectors ``(..., 2800)`` -> embedded proposition probabilities ``(..., DIM)``:
    each of ``names`` the product of its atoms' probe probabilities (a probed one: its own)."""

    def __init__(self, probes: torch.nn.Linear, names) -> None:
        super().__init__()
        column = {name: i for i, name in enumerate(probed(names))}
        products = conjoined(names)
        self.probes, self.embedding = probes, embedding(len(names))
        self.atoms = [[column[atom] for atom in products.get(name, (name,))] for name in names]

    def forward(self, grid: torch.Tensor) -> torch.Tensor:
        p = torch.sigmoid(self.probes(grid.float()))
        return self.embedding(torch.stack([p[..., atoms].prod(dim=-1) for atoms in self.atoms],
                                          dim=-1))


@dataclasses.dataclass(frozen=True)
class CachedGrid:
    """A video's grid features read from the cache, standing where a segment reader stands."""

    array: np.ndarray  # (C, T, 2800)
    n_frames: int


class PropositionBackbone(EfficientNetLite0GridBackbone):
    """The grid backbone followed by the fitted proposition probes (see the module docstring).

    ``weights`` is the head file; the grid's own settings (input size, frames a segment,
    crops) are those the head was fitted on and must be given the same.
    """

    name = "propositions"
    pooling = f"{EfficientNetLite0GridBackbone.pooling}-probes-conjoined-embedded-{DIM}"

    def _build(self) -> torch.nn.Module:
        if self.weights is None:
            raise TimidError("the propositions backbone needs its fitted head: `timid extract "
                             "--backbone propositions` fits it on a dataset's train split")
        probes, self.head_meta = load_head(self.weights)
        asked = {"input_size": self.input_size, "frames_per_segment": self.frames_per_segment,
                 "crops": self.crops, "precision": self.precision}
        fitted = {key: self.base_request.get(key) for key in asked}
        if asked != fitted:
            raise TimidError(f"{self.weights}: the head was fitted on grid features made with "
                             f"{fitted}, not {asked}")
        network = super()._build()
        head = _Head(probes, self.head_meta["propositions"])
        self.head = head.eval().requires_grad_(False).to(self.device)
        return network

    @classmethod
    def fitted_config(cls, dataset: str, config, root=None, *, fit: bool = True,
                      **extract_options):
        """``config`` with the dataset's head as its weights when it names none: with ``fit``,
        the grid features of ``dataset`` are extracted (:func:`timid.features.cache.extract_dataset`,
        ``extract_options`` go there) and the head is fitted when it is missing or was fitted
        on other train features."""
        if config.weights is not None:
            return config
        path = head_path(dataset, root)
        if fit:
            from timid.features.cache import backbone_for, extract_dataset

            base = dataclasses.replace(config, backbone=BASE)
            summary = extract_dataset(dataset, base, root=root, **extract_options)
            if summary["failed"]:
                raise TimidError(f"{dataset}: {len(summary['failed'])} video(s) have no grid "
                                 "features to fit the perception probes on")
            request = backbone_for(base).metadata()
            segments = train_segments(dataset, request, root)
            if not _head_is_current(path, segments_digest(*segments[:2])):
                fit_head(dataset, request, segments, path)
        return dataclasses.replace(config, weights=str(path))

    @property
    def network_weights(self) -> str | None:
        return self.base_request["weights"]

    def _weights_path(self) -> Path:
        return Path(self.weights)

    @property
    def base_request(self) -> dict[str, Any]:
        """The grid backbone's metadata the head was fitted on."""
        return self.head_meta["base"]

    @property
    def dim(self) -> int:
        return DIM

    def pool_segment(self, embeddings: torch.Tensor) -> torch.Tensor:
        return self.head(super().pool_segment(embeddings))

    def job_reader(self, job: dict[str, Any]):
        """The grid's cached features of the job's video when they are sound, else its video."""
        out = Path(job["out"])  # features/<dataset>/propositions/<video>.npy
        cached = out.parents[1] / BASE / out.name
        try:
            array = check_feature_entry(cached, self.base_request, job["n_frames"],
                                        job["video_sha256"])
        except TimidError:
            return super().job_reader(job)
        return CachedGrid(array, job["n_frames"])

    def extract_video_from(self, reader) -> np.ndarray:
        if not isinstance(reader, CachedGrid):
            return super().extract_video_from(reader)
        with torch.inference_mode():
            features = self.head(torch.from_numpy(reader.array)).numpy()
        return features[0] if self.crops == 1 else features
