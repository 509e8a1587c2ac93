"""Small synthetic videos and datasets for the feature tests (helpers, no tests here)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from timid import paths
from timid.manifest import Episode, Manifest, save_manifest

SIZE = 64


def write_video(path: Path, n_frames: int, size: int = SIZE, fps: int = 8, seed: int = 0) -> Path:
    """An mp4 of a bright square moving over a noisy background."""
    path.parent.mkdir(parents=True, exist_ok=True)
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (size, size))
    rng = np.random.default_rng(seed)
    background = rng.integers(0, 80, (size, size, 3), dtype=np.uint8)
    for i in range(n_frames):
        frame = background.copy()
        x = (3 * i + seed * 7) % (size - 12)
        frame[20:32, x:x + 12] = (40, 200, 250)
        writer.write(frame)
    writer.release()
    return path


def make_dataset(root: Path, name: str = "unit", episodes: int = 2, n_frames: int = 40,
                 views: tuple[str, ...] = ("top", "side_a"), size: int = SIZE) -> Manifest:
    """A dataset of ``episodes`` executions with ``views`` each, manifest included."""
    eps = []
    for i in range(episodes):
        ep = Episode(id=f"ep{i:03d}", task="mutex" if i % 2 == 0 else "ordering", layout=0,
                     domain="sim", label=i % 2, split="train", n_frames=n_frames, fps=8,
                     views=views)
        for j, view in enumerate(views):
            write_video(paths.video_path(name, ep.id, view, root), n_frames, size, seed=3 * i + j)
        labels = np.zeros(n_frames, dtype=np.uint8)
        labels[n_frames // 2:] = ep.label
        paths.labels_path(name, ep.id, root).parent.mkdir(parents=True, exist_ok=True)
        np.save(paths.labels_path(name, ep.id, root), labels)
        eps.append(ep)
    manifest = Manifest(name=name, config={}, episodes=eps)
    save_manifest(manifest, root)
    return manifest
