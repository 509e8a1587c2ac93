"""The restarts study's replay (timid.experiments.restarts): the engine's rule, bar by bar."""

from __future__ import annotations

import pandas as pd
import pytest

from timid.experiments.restarts import replay
from timid.models.timid.config import TIMIDSettings

RECIPE = TIMIDSettings(restarts=2, max_restarts=4)


def table(task: str, seed: int, sufficiency, val, test, flagged=None) -> list[dict]:
    flagged = flagged or [0.2] * len(sufficiency)
    return [{"task": task, "seed": seed, "restart": k, "val_sufficiency": s, "val_flagged": f,
             "val_F1": v, "test_F1": t}
            for k, (s, v, t, f) in enumerate(zip(sufficiency, val, test, flagged))]


def test_a_higher_bar_trains_more_restarts_and_keeps_one_sufficient_for_it():
    rows = pd.DataFrame(table("ordering", 0, [0.6, 0.1, 0.95, 0.3], [0.4, 0.1, 0.8, 0.3],
                              [0.5, 0.1, 0.7, 0.2])
                        + table("ordering", 1, [1.0, 0.2, 0.1, 0.9], [0.9, 0.2, 0.1, 0.8],
                                [0.6, 0.2, 0.1, 0.7]))
    result = replay(rows, RECIPE, bars=(0.5, 0.9)).set_index("sufficient")
    low, high = result.loc[0.5], result.loc[0.9]
    assert low["trainings"] == 4 and high["trainings"] == 5  # seed 0 goes on to its third at 0.9
    assert low["test F1 per seed"] == "50.0 60.0" and high["test F1 per seed"] == "70.0 60.0"
    assert high["val F1 mean"] == pytest.approx(85.0)


def test_no_run_trains_more_than_its_most_restarts():
    rows = pd.DataFrame(table("mutex", 0, [0.0] * 4, [0.1, 0.2, 0.3, 0.4], [0.1] * 4))
    result = replay(rows, RECIPE, bars=(1.0,))
    assert result["trainings"].tolist() == [4]


def test_of_those_sufficient_for_the_bar_the_least_flagging_is_kept():
    rows = pd.DataFrame(table("ordering", 0, [1.0, 0.6, 0.2, 0.7], [0.5, 0.7, 0.1, 0.6],
                              [0.4, 0.8, 0.1, 0.6], flagged=[0.6, 0.2, 0.1, 0.3]))
    result = replay(rows, TIMIDSettings(restarts=4), bars=(0.5, 0.8)).set_index("sufficient")
    assert result.loc[0.5, "test F1 per seed"] == "80.0"  # restart 1: sufficient, flags least
    assert result.loc[0.8, "test F1 per seed"] == "40.0"  # only restart 0 is sufficient for 0.8


def test_the_most_sufficient_rule_replays_beside_the_engine_s():
    from timid.engine import most_sufficient

    rows = pd.DataFrame(table("ordering", 0, [1.0, 0.6, 0.2, 0.7], [0.5, 0.7, 0.1, 0.6],
                              [0.4, 0.8, 0.1, 0.6], flagged=[0.6, 0.2, 0.1, 0.3]))
    result = replay(rows, TIMIDSettings(restarts=4), bars=(0.5, 0.8), keep=most_sufficient)
    assert result["test F1 per seed"].tolist() == ["40.0", "40.0"]  # restart 0 at every bar


def test_the_study_on_another_backbone_has_a_table_of_its_own():
    from timid.experiments.restarts import table_path

    assert table_path("default").name == "restarts_default.csv"
    assert table_path("default", "trace").name == "restarts_default_trace.csv"
    assert table_path("default", "trace").parent == table_path("default").parent
