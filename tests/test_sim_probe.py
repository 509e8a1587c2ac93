"""The order-free probe: its statistics by hand, and that it sees a shortcut and not noise."""

import numpy as np
import pandas as pd
import pytest

from timid.sim.probe import STATISTICS, order_free_statistics, probe_auc


def test_order_free_statistics_by_hand():
    trace = [set(), {"lion"}, {"lion"}, set(), {"lion", "ball"}, {"ball"}, set(), set()]
    positions = np.zeros((8, 2, 3))
    positions[1:, 0, 0] = 0.3  # robot 0 moves 0.3 m between frames 0 and 1
    positions[5:, 1, 1] = 0.4  # robot 1 moves 0.4 m between frames 4 and 5
    stats = order_free_statistics(trace, positions, fps=2)
    assert stats["share_lion"] == 3 / 8 and stats["share_ball"] == 2 / 8
    assert stats["visits_lion"] == 2 and stats["visits_ball"] == 1
    assert stats["longest_lion"] == 1.0 and stats["longest_ball"] == 1.0  # 2 frames at 2 fps
    assert stats["idle_share"] == pytest.approx(5 / 7)
    assert stats["path_length"] == pytest.approx(0.7)
    assert stats["seconds"] == 4.0
    assert set(stats) == set(STATISTICS)


def _table(rng, shift):
    rows = []
    for task in ("mutex", "ordering"):
        for pair in range(40):
            for label in (0, 1):
                stats = {name: rng.normal() for name in STATISTICS}
                stats["longest_ball"] += shift * label
                rows.append({"task": task, "label": label, "group": pair, **stats})
    return pd.DataFrame(rows)


def test_probe_sees_a_stay_length_shortcut_and_not_noise():
    rng = np.random.default_rng(0)
    assert all(v > 0.9 for v in probe_auc(_table(rng, shift=3.0)).values())
    assert all(abs(v - 0.5) < 0.15 for v in probe_auc(_table(rng, shift=0.0)).values())


def _simulated_row(packed):
    from timid.sim.generate import simulate
    from timid.sim.probe import order_free_statistics

    job, config = packed
    _, poses, trace, _ = simulate(job, config)
    return {"task": job.task, "label": job.label, "group": f"{job.layout}-{job.plan // 2}",
            **order_free_statistics(trace, np.round(poses, 4), config.fps)}


@pytest.mark.slow
@pytest.mark.parametrize("tasks", [("mutex", "ordering"), ("exclusive",)])
def test_default_profile_has_no_order_free_shortcut(tasks):
    """The executions of layout l0 (26 per task, simulated without rendering) of the default profile
    holding ``tasks`` (mutex and ordering: its own dataset): order-free statistics must not tell a
    mistake from a normal execution (ROC-AUC <= 0.65)."""
    import multiprocessing

    from timid.profiles import get_profile, with_tasks
    from timid.sim.episodes import plan_jobs

    config = with_tasks(get_profile("default"), tasks).dataset
    jobs = [(job, config) for job in plan_jobs(config, 0) if job.domain == "sim" and job.layout == 0]
    assert len(jobs) == 26 * len(tasks)
    with multiprocessing.get_context("spawn").Pool(2) as pool:
        table = pd.DataFrame(pool.map(_simulated_row, jobs))
    assert table.groupby("task")["label"].mean().tolist() == [0.5] * len(tasks)
    scores = probe_auc(table)
    assert set(scores) == set(tasks)
    assert all(score <= 0.65 for score in scores.values()), scores
