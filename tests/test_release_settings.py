"""The ``release`` variants of TIMID and PEL4VAD train as the authors' scripts do (``main.py``,
``src/configs.py`` of TIMID's release), their crops are fused as its test fuses them, and the book
shows them beside the defaults on the same cells."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pandas as pd
import pytest
import torch

from timid.data import LoadedVideo, TrainingData
from timid.experiments import chapters
from timid.models import MODELS
from timid.models.pel4vad.lightning_model import PEL4VADModule
from timid.models.timid.lightning_model import TIMIDModule
from timid.profiles import get_profile


def data(task="mutex", crops=1):
    rng = np.random.default_rng(0)
    items = [LoadedVideo(f"v{i}", i % 2, rng.normal(size=(crops, 7, 12)).astype(np.float32))
             for i in range(4)]
    return TrainingData("d", task, items, items, {}, rng.normal(size=(2, 6)).astype(np.float32))


def build(cls, variant, task="mutex", profile="default", crops=1):
    torch.manual_seed(0)
    return cls.from_data(data(task, crops), cls.settings(get_profile(profile)), variant)


def learning_rates(module, epochs):
    """The learning rate of each of ``epochs`` epochs, the schedule stepped once an epoch."""
    config = module.configure_optimizers()
    optimizer, schedule = config["optimizer"], config["lr_scheduler"]
    rates = []
    for _ in range(epochs):
        rates.append(optimizer.param_groups[0]["lr"])
        optimizer.step()
        schedule.step()
    return np.array(rates)


def cosine(lr, period, epochs):
    """main.py: CosineAnnealingLR(T_max=period, eta_min=0): lr (1 + cos(pi e / period)) / 2."""
    return np.array([lr * (1 + math.cos(math.pi * e / period)) / 2 for e in range(epochs)])


def test_timid_release_trains_with_the_authors_recipe_and_a_60_epoch_cosine():
    release, full = build(TIMIDModule, "release"), build(TIMIDModule, "full")
    recipe = release.recipe
    assert (recipe.lr, recipe.batch_size, recipe.schedule_period, recipe.epochs) == (5e-5, 12, 60, 50)
    assert release.config.dropout == 0.2 == full.config.dropout  # the default profile's too
    heavier = dataclasses.replace(get_profile("default").train, dropout=0.5)
    assert TIMIDModule.from_data(data("mutex", 1), heavier, "release").config.dropout == 0.2
    assert TIMIDModule.from_data(data("mutex", 1), heavier, "full").config.dropout == 0.5
    assert release.loader_arguments()["batch_size"] == 12
    np.testing.assert_allclose(learning_rates(release, 50), cosine(5e-5, 60, 50), rtol=1e-6)
    np.testing.assert_allclose(learning_rates(full, 50), cosine(full.recipe.lr, 50, 50), rtol=1e-6)
    assert learning_rates(release, 50)[-1] > 3e-6 > learning_rates(full, 50)[-1]
    assert build(TIMIDModule, "release_temporal_only").config.head_kernel == 3


def test_pel4vad_schedules_over_60_epochs_as_its_source_does():
    for variant in ("default", "release"):
        module = build(PEL4VADModule, variant)
        np.testing.assert_allclose(learning_rates(module, 50), cosine(module.recipe.lr, 60, 50),
                                   rtol=1e-6)


def test_pel4vad_release_takes_the_settings_of_timids_authors():
    # src/configs.py, dataset4/dataset5 (mutex, ordering): win_size 9, gamma 0.08, bias 0.2,
    # norm on, t_step 3, temp 0.005, lamda 1, smooth 'None'; base: lr 5e-5, dropout 0.2, batch 12
    module = build(PEL4VADModule, "release")
    config, recipe = module.config, module.recipe
    assert (config.window, config.gamma, config.bias, config.power_norm, config.kernel) == \
        (9, 0.08, 0.2, True, 3)
    assert (config.dropout, config.temperature, config.smoothing) == (0.2, 0.005, "none")
    assert (recipe.lr, recipe.batch_size, recipe.alignment_weight) == (5e-5, 12, 1.0)
    assert module.model.classifier.kernel_size == (3,) and module.model.dropout.p == 0.2
    assert module.model.logit_scale.item() == pytest.approx(math.log(1 / 0.005))
    default = build(PEL4VADModule, "default")
    assert (default.config.kernel, default.config.smoothing, default.recipe.batch_size) == (9, "slide", 16)
    assert MODELS["pel4vad"].variants == ("default", "release")


@pytest.mark.parametrize("task", ["bridge", "grasp"])
def test_on_the_bridge_benchmark_the_release_variants_take_its_settings(task):
    # src/configs.py, bridge: bias 0.1, lamda 1.2 (and win_size 8); the robot benchmarks': 0.2, 1
    timid = build(TIMIDModule, "release", task)
    assert (timid.config.beta, timid.recipe.contrastive_weight, timid.criterion.contrastive_weight) \
        == (0.1, 1.2, 1.2)
    pel4vad = build(PEL4VADModule, "release", task)
    assert (pel4vad.config.bias, pel4vad.config.window, pel4vad.recipe.alignment_weight) == \
        (0.1, 8, 1.2)
    full = build(TIMIDModule, "full", task)  # the profile's own recipe, Bridge or not
    profile = get_profile("default").train
    assert (full.config.beta, full.recipe.contrastive_weight) == (0.2, profile.contrastive_weight)
    mutex = build(TIMIDModule, "release", "mutex")
    assert (mutex.config.beta, mutex.recipe.contrastive_weight, mutex.recipe.restarts) == (0.2, 1.0, 1)


def test_timid_fuses_crops_by_the_sigmoid_of_their_mean_logit():
    # src/test.py: logits = torch.mean(logits, 0) over the crops, the sigmoid taken afterwards
    module = build(TIMIDModule, "release", crops=3).eval()
    video = data(crops=3).train[1]
    features = torch.as_tensor(video.load_features())
    with torch.no_grad():
        module.model.classifier.weight.mul_(30)  # logits of several units, where the two differ
        logits = module(features, torch.full((3,), 7)).logits.numpy()
    want = 1 / (1 + np.exp(-logits.mean(0)))
    np.testing.assert_allclose(module.score_video(video), want, rtol=1e-5)
    assert np.abs(want - (1 / (1 + np.exp(-logits))).mean(0)).max() > 1e-2


def test_pel4vad_fuses_crops_by_the_mean_of_their_probabilities_as_its_source_does():
    # PEL4VAD's model.py ends in a sigmoid and its test.py averages those outputs over the crops;
    # the release variant does not smooth them
    module = build(PEL4VADModule, "release", crops=3).eval()
    video = data(crops=3).train[0]
    features = torch.as_tensor(video.load_features())
    with torch.no_grad():
        probabilities = module(features, torch.full((3,), 7)).probabilities.numpy()
    np.testing.assert_allclose(module.score_video(video), probabilities.mean(0), rtol=1e-5)


def test_the_release_rows_stand_beside_the_defaults_on_the_same_cells():
    for profile in ("tiny", "default"):
        cells = chapters.releases(profile)
        pairs = {(c.model, c.variant) for c in cells}
        assert pairs == {("timid", "full"), ("timid", "release"), ("pel4vad", "default"),
                         ("pel4vad", "release")}
        for model, variant in pairs:
            mine = {(c.task, c.seed) for c in cells if (c.model, c.variant) == (model, variant)}
            assert mine == {(t, s) for t in chapters.ablation_tasks(profile)
                            for s in chapters.side_seeds(profile)}
        ablation = {c for c in chapters.ablation(profile) if c.variant in ("full", "release")
                    and c.seed in chapters.side_seeds(profile)
                    and c.task in chapters.ablation_tasks(profile)}
        assert ablation <= set(cells)  # TIMID's rows are chapter 05's ablation cells themselves
    compared = {(c.model, c.variant) for c in chapters.comparison("default")[0]}
    assert ("pel4vad", "default") in compared and ("pel4vad", "release") not in compared


def test_the_release_tables_show_both_rows_and_the_gap_of_each_model():
    from timid.experiments.report import release_table, releases_against_defaults
    from timid.experiments.stats import aggregate

    rows = [("default", model, variant, task, seed, domain, metric, value)
            for model, variant, f1 in (("timid", "full", 0.6), ("timid", "release", 0.3),
                                       ("timid", "no_prior", 0.5), ("pel4vad", "default", 0.4),
                                       ("pel4vad", "release", 0.41))
            for task in (["ordering", "mutex"] if variant in ("full", "default") else ["ordering"])
            for seed, noise in enumerate((-0.01, 0.0, 0.01))
            for domain in ("sim", "shifted")
            for metric, value in (("F1", f1 + noise), ("roc_auc", 0.7 + noise))]
    summary = aggregate(pd.DataFrame(rows, columns=["dataset", "model", "variant", "task", "seed",
                                                    "domain", "metric", "value"]))
    table = release_table(summary, chapters.RELEASES, "default")  # mutex has no release: left out
    assert list(table.index) == [("ordering", "timid", "full"), ("ordering", "timid", "release"),
                                 ("ordering", "pel4vad", "default"), ("ordering", "pel4vad", "release")]
    assert table.loc[("ordering", "timid", "release"), "F1 (%)"] == "30.0 ± 1.0"
    assert set(table["seeds"]) == {3}
    gaps = releases_against_defaults(summary, chapters.RELEASES)
    assert gaps[["against", "release", "difference", "verdict"]].values.tolist() == [
        ["timid/full", "30.0 ± 1.0", -30.0, "loss"], ["pel4vad/default", "41.0 ± 1.0", 1.0, "within noise"]]
