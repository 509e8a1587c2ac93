"""The dataset manifest: what a generated dataset holds, and its checksums.

``<data root>/<dataset>/manifest.json`` is the contract between dataset
creation (:mod:`timid.sim`), feature extraction and training. One *episode* is
one execution of a task; it is recorded from one or more *views*, each view a
video. All views of an episode share its frame labels, trace, label and split.
The dataset's name and every episode id, task and view become parts of paths:
each must be a safe name (:func:`timid.paths.check_name`), checked as the
manifest is read, before any file of it is touched.
"""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from timid import paths
from timid.io import atomic_write_json, read_json, sha256_file

SPLITS = ("train", "val", "test")
DOMAINS = ("sim", "shifted")
MANIFEST_VERSION = 1


@dataclass(frozen=True)
class Episode:
    """One execution: its task, layout, domain, video-level label and split."""

    id: str
    task: str
    layout: int
    domain: str
    label: int
    split: str
    n_frames: int
    fps: int
    views: tuple[str, ...]
    plan: int = 0
    seed: int = 0

    def __post_init__(self) -> None:
        paths.check_name(self.id, "episode id")
        paths.check_name(self.task, f"episode {self.id}: task")
        for view in self.views:
            paths.check_name(view, f"episode {self.id}: view")
        if self.split not in SPLITS:
            raise ValueError(f"episode {self.id}: split {self.split!r} not in {SPLITS}")
        if self.domain not in DOMAINS:
            raise ValueError(f"episode {self.id}: domain {self.domain!r} not in {DOMAINS}")
        if self.label not in (0, 1):
            raise ValueError(f"episode {self.id}: label must be 0 or 1, got {self.label!r}")

    def video_keys(self) -> list[str]:
        return [paths.video_key(self.id, view) for view in self.views]


@dataclass
class Manifest:
    """A dataset: its name, generator config, episodes and file checksums."""

    name: str
    config: dict[str, Any]
    episodes: list[Episode]
    files: dict[str, str] = field(default_factory=dict)
    seed: int = 0
    code_version: str = ""
    version: int = MANIFEST_VERSION

    def __post_init__(self) -> None:
        paths.check_name(self.name, "dataset name")

    def select(self, task: str | None = None, split: str | None = None,
               domain: str | None = None) -> list[Episode]:
        """Episodes matching every criterion given."""
        return [
            ep for ep in self.episodes
            if (task is None or ep.task == task)
            and (split is None or ep.split == split)
            and (domain is None or ep.domain == domain)
        ]

    def to_json(self) -> dict[str, Any]:
        data = asdict(self)
        data["episodes"] = [asdict(ep) | {"views": list(ep.views)} for ep in self.episodes]
        return data

    @classmethod
    def from_json(cls, data: dict[str, Any], source: str = "manifest") -> Manifest:
        try:
            episodes = [Episode(**(ep | {"views": tuple(ep["views"])})) for ep in data["episodes"]]
            return cls(
                name=data["name"], config=data["config"], episodes=episodes,
                files=data.get("files", {}), seed=data.get("seed", 0),
                code_version=data.get("code_version", ""),
                version=data.get("version", MANIFEST_VERSION),
            )
        except (KeyError, TypeError, ValueError) as err:
            raise ValueError(f"{source}: malformed manifest ({err})") from None
        except paths.UnsafeName as err:
            raise paths.UnsafeName(f"{source}: {err}") from None


def load_manifest(dataset: str, root: str | os.PathLike | None = None) -> Manifest:
    """Read ``<root>/<dataset>/manifest.json`` with an error naming the file."""
    path = paths.manifest_path(dataset, root)
    if not path.exists():
        raise FileNotFoundError(
            f"{path}: no manifest; generate the dataset first (timid generate --profile {dataset})"
        )
    return Manifest.from_json(read_json(path), source=str(path))


def save_manifest(manifest: Manifest, root: str | os.PathLike | None = None) -> Path:
    path = paths.manifest_path(manifest.name, root)
    atomic_write_json(path, manifest.to_json())
    return path


def verify_checksums(manifest: Manifest, root: str | os.PathLike | None = None) -> list[str]:
    """Relative paths whose sha256 differs from the manifest or that are missing."""
    base = paths.dataset_dir(manifest.name, root)
    bad = []
    for rel, expected in sorted(manifest.files.items()):
        file = base / rel
        if not file.exists() or sha256_file(file) != expected:
            bad.append(rel)
    return bad
