"""Committed dataset manifests (``data_manifests/``): write them, rebuild and verify from them.

A committed manifest is a dataset's manifest without a data root: the profile's name,
generator config, seed, episodes and the sha256 of every file. Rebuilding one generates
the dataset with that config and seed and checks every checksum.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from timid import paths
from timid.errors import TimidError
from timid.executors import Executor
from timid.io import atomic_write_json, read_json
from timid.manifest import Manifest
from timid.profiles import get_profile
from timid.sim.generate import dataset_config_from, generate_dataset

COMMITTED_DIR = paths.REPO_ROOT / "data_manifests"


def committed_path(name_or_path: str) -> Path:
    """``data_manifests/tiny``, ``tiny``, or a path to a ``.json`` file."""
    path = Path(name_or_path)
    candidates = [path, path.with_suffix(".json"), COMMITTED_DIR / path.name, COMMITTED_DIR / f"{path.name}.json"]
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    raise FileNotFoundError(f"{name_or_path}: no such committed manifest "
                            f"(looked for {', '.join(map(str, candidates))})")


def write_committed(manifest: Manifest, path: str | Path, note: str = "") -> Path:
    data = manifest.to_json()
    if note:
        data["note"] = note
    atomic_write_json(path, data)
    return Path(path)


def rebuild(committed: str, root=None, workers: int | None = None, progress: bool = True,
            executor: Executor | None = None) -> Manifest:
    """Generate the dataset a committed manifest describes (on ``executor``, default this
    machine's pool of ``workers``) and verify its checksums (TimidError on mismatch)."""
    path = committed_path(committed)
    data = read_json(path)
    expected = Manifest.from_json(data, source=str(path))
    config = expected.config
    if "dataset" not in config or "profile" not in config:
        raise TimidError(f"{path}: committed manifest has no config.profile / config.dataset")
    profile = replace(get_profile(config["profile"]), dataset=dataset_config_from(config["dataset"]))
    built = generate_dataset(profile, root=root, seed=expected.seed, workers=workers, progress=progress,
                             executor=executor)
    if not expected.files:
        return built
    missing = sorted(set(expected.files) - set(built.files))
    differ = sorted(rel for rel, digest in expected.files.items()
                    if rel in built.files and built.files[rel] != digest)
    extra = sorted(set(built.files) - set(expected.files))
    if missing or differ or extra:
        parts = [f"{label}: {', '.join(items[:20])}{' ...' if len(items) > 20 else ''}"
                 for label, items in (("differ", differ), ("missing", missing), ("unexpected", extra)) if items]
        raise TimidError(f"{path}: rebuilt dataset does not match the committed checksums "
                         f"({len(differ) + len(missing) + len(extra)} files; " + "; ".join(parts) + ")")
    return built
