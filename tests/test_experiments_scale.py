"""A profile's executions sampled without rendering (timid.sim.probe.simulated_table) and their
summary (timid.experiments.scale)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest

from timid.experiments import scale
from timid.profiles import get_profile
from timid.sim import probe
from timid.sim.episodes import plan_jobs
from timid.sim.motion import MIN_GAP

SMALL = replace(get_profile("tiny").dataset, fps=5)


def test_closest_robots_is_the_smallest_centre_distance_of_any_pair_over_the_execution():
    positions = np.zeros((2, 3, 3))
    positions[:, 1, 0] = [3.0, 1.0]  # robot 1 comes to 1 m of robot 0 ...
    positions[:, 2, :2] = [[0.0, 5.0], [1.0, 0.6]]  # ... and robot 2 to 0.6 m of robot 1
    assert probe.closest_robots(positions) == pytest.approx(0.6)
    assert math.isinf(probe.closest_robots(np.zeros((4, 1, 2))))


@pytest.fixture(scope="module")
def sampled():
    return probe.simulated_table(SMALL, seed=3)


def test_every_planned_simulated_execution_is_sampled_in_plan_order(sampled):
    jobs = [job for job in plan_jobs(SMALL, 3) if job.domain == "sim"]
    assert list(sampled["episode"]) == [job.id for job in jobs]
    assert list(sampled["label"]) == [job.label for job in jobs]
    assert (sampled["seconds"] == sampled["frames"] / SMALL.fps).all()
    assert (sampled["closest_robots"] >= MIN_GAP - 1e-3).all()  # no step goes below the gap
    assert sampled["idle_share"].between(0, 0.3).all()


def test_the_summary_counts_each_class_per_task_and_layout(sampled):
    summary = scale.sampled_summary(sampled).set_index(["task", "layout"])
    for (task, layout), row in summary.iterrows():
        rows = sampled[(sampled["task"] == task) & (sampled["layout"] == layout)]
        assert (row["normal"], row["mistake"]) == ((rows["label"] == 0).sum(), (rows["label"] == 1).sum())
        assert row["seconds_min"] <= row["seconds_mean"] <= row["seconds_max"]
        assert row["closest_robots"] == rows["closest_robots"].min()


def test_two_workers_sample_the_same_executions_as_one(sampled):
    pd.testing.assert_frame_equal(probe.simulated_table(SMALL, seed=3, workers=2),
                                  sampled)
