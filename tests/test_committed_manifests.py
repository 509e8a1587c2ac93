"""The committed manifests (data_manifests/) are current and the tiny one rebuilds to its checksums."""

from __future__ import annotations

import json

import pytest

from timid import paths
from timid.io import sha256_file
from timid.sim.committed import rebuild
from timid.sim.generate import code_version

COMMITTED = ("tiny", "default", "paper")


def committed(name: str) -> dict:
    return json.loads((paths.REPO_ROOT / "data_manifests" / f"{name}.json").read_text())


@pytest.mark.parametrize("name", COMMITTED)
def test_committed_manifest_is_from_the_current_generator(name):
    """A manifest made by older generator code would rebuild other videos: regenerate it."""
    assert committed(name)["code_version"] == code_version(), \
        f"data_manifests/{name}.json is stale: rebuild it with the current generator"


@pytest.mark.slow
def test_the_tiny_committed_manifest_rebuilds_and_every_checksum_matches(tmp_path):
    expected = committed("tiny")
    built = rebuild("tiny", root=tmp_path, workers=2, progress=False)  # raises on any mismatch
    assert built.files == expected["files"] and len(expected["files"]) > 0
    # the digests in the rebuilt manifest are those of the files on disk
    folder = tmp_path / "tiny"
    assert {rel: sha256_file(folder / rel) for rel in expected["files"]} == expected["files"]
