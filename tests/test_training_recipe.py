"""One training recipe that every features model's settings compose, with its checks written once."""

from __future__ import annotations

import pytest

from timid.models import MODELS, get_model
from timid.models.recipe import SELECTIONS, MILRecipe, TrainingRecipe
from timid.profiles import get_profile


def features_models():
    return [name for name in MODELS if get_model(name).inputs == "features"]


@pytest.mark.parametrize("name", features_models())
def test_every_features_model_trains_by_the_shared_recipe(name):
    settings = get_model(name).settings(get_profile("default"))
    assert isinstance(settings, TrainingRecipe)
    if get_model(name).learning_type == "weak":  # they keep a checkpoint by select
        assert isinstance(settings, MILRecipe)


@pytest.mark.parametrize("name", [n for n in features_models() if get_model(n).learning_type == "weak"])
def test_a_weak_models_select_and_schedule_are_checked_once_with_one_message(name):
    settings = type(get_model(name).settings(get_profile("default")))
    with pytest.raises(ValueError, match=r"unknown select 'newest' \(choose from: auc, best, last\)"):
        settings(select="newest")
    with pytest.raises(ValueError, match="schedule_period must be at least 1"):
        settings(schedule_period=0)
    assert settings(epochs=7, schedule_period=None).period == 7
    assert settings(epochs=7, schedule_period=60).period == 60


@pytest.mark.parametrize("field, value", [("epochs", 0), ("batch_size", 0), ("max_seqlen", 0), ("lr", 0.0)])
def test_the_recipe_refuses_sizes_below_one_and_a_learning_rate_of_zero(field, value):
    with pytest.raises(ValueError, match=field):
        TrainingRecipe(**{field: value})


def test_the_network_checks_of_a_settings_class_still_run():
    from timid.models.pel4vad.config import PEL4VADSettings

    with pytest.raises(ValueError, match="not divisible by heads"):
        PEL4VADSettings(hidden_dim=10, heads=3)
    assert SELECTIONS == ("auc", "best", "last")
