"""The normal-only TIMID: pseudo-mistakes by hand, and training that never sees a mistake video."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import torch
from test_data import BACKBONE, ENCODER, make_feature_tree

from timid.data import VideoDataModule, load_training_data
from timid.engine import Run, load, train, training_items
from timid.models import get_model
from timid.models.timid_pseudo.synthesis import overlap, pseudo_mistake, pseudo_mistakes, reorder
from timid.profiles import get_profile

TINY = dict(profile="tiny", backbone=BACKBONE, prompt_encoder=ENCODER)  # Run fields


def steps(values, pad=0):
    """``(T, 1)`` features holding ``values`` then ``pad`` padded steps of -1."""
    return torch.tensor([[float(v)] for v in [*values, *([-1] * pad)]])


def test_reorder_rotates_the_valid_steps_and_keeps_the_padding():
    out = reorder(steps(range(6), pad=2), 6, 2)
    assert out[:, 0].tolist() == [2, 3, 4, 5, 0, 1, -1, -1]


def test_overlap_averages_one_window_with_another():
    out = overlap(steps(range(6)), start=1, source=4, width=2)
    assert out[:, 0].tolist() == [0, 2.5, 3.5, 3, 4, 5]


@pytest.mark.parametrize("length", [2, 5, 8, 13, 40])
def test_drawn_reorders_cut_in_the_middle_half(length):
    x = steps(range(length), pad=3)
    generator = torch.Generator().manual_seed(length)
    for _ in range(20):
        out = pseudo_mistake(x, length, "reorder", generator)[:, 0].tolist()
        cut = int(out[0])  # the step that now comes first
        assert max(1, int(np.ceil(length / 4))) <= cut <= max(1, (3 * length) // 4)
        assert out[:length] == [*range(cut, length), *range(cut)]
        assert out[length:] == [-1, -1, -1]


@pytest.mark.parametrize("length", [4, 9, 16, 41])
def test_drawn_overlaps_mix_one_window_with_a_disjoint_one(length):
    x = steps(10 * np.arange(length), pad=2)
    width = max(1, length // 4)
    generator = torch.Generator().manual_seed(length)
    for _ in range(20):
        out = pseudo_mistake(x, length, "overlap", generator)[:, 0].numpy()
        changed = np.flatnonzero(out != x[:, 0].numpy())
        assert len(changed) == width and np.all(np.diff(changed) == 1)
        start = changed[0]
        source = 2 * out[start] / 10 - start  # (10 a + 10 b) / 2 = out: b = 2 out / 10 - a
        assert abs(source - start) >= width and 0 <= source <= length - width
        np.testing.assert_allclose(out[changed], (10 * changed + 10 * (changed - start + source)) / 2)


def test_a_one_step_video_is_left_as_it_is():
    x = steps([7], pad=2)
    assert pseudo_mistake(x, 1, "overlap").tolist() == x.tolist()
    with pytest.raises(ValueError, match="unknown pseudo-mistake 'swap'"):
        pseudo_mistake(x, 1, "swap")


def test_a_batch_gets_one_pseudo_mistake_per_video_of_the_given_kinds():
    features = torch.stack([steps(range(8)), steps(range(8))])
    out = pseudo_mistakes(features, torch.tensor([8, 5]), ("reorder",),
                          torch.Generator().manual_seed(0))
    for row, length in zip(out[:, :, 0].tolist(), (8, 5)):
        assert sorted(row[:length]) == list(range(length)) and row[:length] != list(range(length))
        assert row[length:] == list(range(length, 8))


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    root = tmp_path_factory.mktemp("pseudo")
    make_feature_tree(root, tasks=("mutex", "ordering"), dim=16, text_dim=8)
    return root


def test_training_steps_see_each_normal_video_and_its_pseudo_mistake(root):
    cls = get_model("timid_pseudo")
    data = training_items(cls, "reorder", load_training_data("synth", "all", BACKBONE, ENCODER,
                                                              root))
    assert data.train and {item.label for item in data.train} == {0}
    module = cls.from_data(data, get_profile("tiny").train, "reorder")
    seen = {}

    def record(logits, features, lengths, labels):
        seen.update(lengths=lengths, labels=labels)
        return {"loss": logits.sum() * 0, "bce": logits.sum() * 0, "contrastive": logits.sum() * 0}

    module.criterion.forward = record
    module.log = lambda *args, **kwargs: None
    batch = next(iter(VideoDataModule(data, 4, 200).train_dataloader()))
    module.training_step(batch, 0)
    assert seen["labels"].tolist() == [0] * 4 + [1] * 4
    assert seen["lengths"].tolist() == batch["lengths"].tolist() * 2


def test_normal_only_training_keeps_the_last_epoch_without_validation(root):
    result = train(Run("synth", "all", model="timid_pseudo", **TINY, settings={"epochs": 2}),
                   out=root / "run", data_root=root, progress=False)
    log = pd.read_csv(result.out_dir / "logs" / "version_0" / "metrics.csv")
    assert "val/bce" not in log and sorted(log["epoch"].dropna().unique()) == [0, 1]
    module = load(result.best_checkpoint)
    assert (module.name, module.hparams.variant, module.task) == ("timid_pseudo", "mixed", "all")
    assert torch.load(result.best_checkpoint, weights_only=False)["epoch"] == 1
    assert {"sim/mutex", "sim/ordering", "sim"} <= set(result.metrics)
    assert 0 <= result.metrics["sim"]["AP"] <= 1
