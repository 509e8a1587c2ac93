"""The tasks beyond the paper's go through the whole pipeline: generated, extracted, trained alone
and together, tested per task (tiny scale, one view, small pictures)."""

from __future__ import annotations

from dataclasses import replace

import pytest

from timid.io import read_json
from timid.profiles import get_profile, with_tasks

TASKS = ("response", "exclusive")  # one over `lion`/`ball`, one over the per-robot `lion2`


@pytest.fixture(scope="module")
def extracted(tmp_path_factory):
    from timid.cli import main
    from timid.sim.generate import generate_dataset

    root = tmp_path_factory.mktemp("more-tasks")
    tiny = get_profile("tiny")
    profile = with_tasks(replace(tiny, dataset=replace(tiny.dataset, image_size=48, views=("top",),
                                                       shifted_per_task=0)), TASKS)
    generate_dataset(profile, root=root, seed=0, workers=1, progress=False)
    common = ["--profile", "tiny", "--data-root", str(root)]
    assert main(["extract", "--dataset", profile.name, "--no-progress", *common]) == 0
    return root, profile.name, common


@pytest.mark.slow
@pytest.mark.parametrize("task, tested", [
    ("response", {"sim"}),
    ("all", {"sim", "sim/response", "sim/exclusive"}),
    ("all-but-exclusive", {"sim/exclusive"}),
])
def test_the_new_tasks_train_alone_together_and_held_out(extracted, tmp_path, task, tested):
    from timid.cli import main

    root, dataset, common = extracted
    out = tmp_path / "run"
    assert main(["train", "--dataset", dataset, "--task", task, "--epochs", "2", "--out", str(out),
                 *common]) == 0
    metrics = read_json(out / "metrics.json")
    assert metrics["task"] == task and metrics["dataset"] == dataset
    assert set(metrics["test"]) == tested
    for found in metrics["test"].values():
        assert found["videos"] > 0 and found["positive_segments"] > 0 and 0 <= found["roc_auc"] <= 1
