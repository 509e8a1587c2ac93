"""Models as plug-ins: the registry, the engine's contract with a model (one-class feeding,
zero-shot without fit, run folders, checkpoint checks, accelerators) and TIMID's crop fusion."""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np
import pandas as pd
import pytest
import torch
from test_data import BACKBONE, ENCODER, make_feature_tree
from test_engine import TINY

from timid.cli import main
from timid.devices import Hardware
from timid.engine import Run, load, train
from timid.errors import TimidError
from timid.models import MODELS, get_model, register
from timid.models.base import MistakeModel
from timid.models.timid.lightning_model import TIMIDModule
from timid.models.timid.loss import topk_count


@dataclass(frozen=True)
class Probe:
    """The probes' settings, the same in every profile."""

    epochs: int = 1


class MeanProbe(MistakeModel):
    """A minimal model: the sigmoid of a learnt scale times each segment's mean feature."""

    name = "probe_one_class"
    learning_type = "one_class"
    seen_labels: list[int] = []

    def __init__(self, feature_dim: int, task: str = "", epochs: int = 1,
                 feature_meta: dict | None = None) -> None:
        super().__init__()
        self.save_hyperparameters()
        self.scale = torch.nn.Parameter(torch.ones(()))

    @classmethod
    def settings(cls, profile):
        return Probe()

    @classmethod
    def from_data(cls, data, settings, variant):
        return cls(data.feature_dim, data.task, settings.epochs, data.feature_meta)

    def trainer_arguments(self):
        return {"max_epochs": self.hparams.epochs}

    def loader_arguments(self):
        return {"batch_size": 4, "max_seqlen": None}

    def training_step(self, batch, batch_idx):
        type(self).seen_labels.extend(batch["labels"].tolist())
        return (self.scale * batch["features"].mean()) ** 2

    def validation_step(self, batch, batch_idx):
        pass

    def configure_optimizers(self):
        return torch.optim.SGD(self.parameters(), lr=0.1)

    def score_video(self, item):
        features = self.video_features(item, self.hparams.feature_dim)
        return torch.sigmoid(self.scale * features.mean((0, 2))).detach().numpy()


class ZeroShotProbe(MeanProbe):
    name = "probe_zero_shot"
    learning_type = "zero_shot"

    def training_step(self, batch, batch_idx):
        raise AssertionError("a zero-shot model is never fitted")


@pytest.fixture
def probes(monkeypatch):
    monkeypatch.setattr("timid.models.MODELS", dict(MODELS))
    register("probe_one_class", "test_models:MeanProbe")
    register("probe_zero_shot", "test_models:ZeroShotProbe")
    MeanProbe.seen_labels.clear()


@pytest.fixture(scope="module")
def tree(tmp_path_factory):
    root = tmp_path_factory.mktemp("models")
    make_feature_tree(root, dim=16, text_dim=8)
    return root


def test_registry_names_and_unknown_model():
    assert get_model("timid") is TIMIDModule
    assert MODELS["timid"].variants[:4] == ("full", "semantic_only", "temporal_only", "release")
    with pytest.raises(TimidError, match=r"unknown model 'pel' \(choose from: timid"):
        get_model("pel")
    with pytest.raises(ValueError, match="already registered"):
        register("timid", "x:Y")


def test_one_class_model_sees_only_normal_training_videos(probes, tree, tmp_path):
    result = train(Run("synth", "mutex", model="probe_one_class", **TINY), out=tmp_path / "oc",
                   data_root=tree, progress=False)
    assert MeanProbe.seen_labels and set(MeanProbe.seen_labels) == {0}
    assert len(MeanProbe.seen_labels) == 4  # 4 of the 8 training videos are normal, one epoch
    assert isinstance(load(result.best_checkpoint), MeanProbe)
    assert {"AP", "F1", "roc_auc"} <= set(result.metrics["sim"])


def test_zero_shot_model_skips_fit_and_is_saved_and_tested(probes, tree, tmp_path):
    result = train(Run("synth", "mutex", model="probe_zero_shot", **TINY), out=tmp_path / "zs",
                   data_root=tree, progress=False)
    assert result.best_checkpoint == tmp_path / "zs" / "checkpoints" / "last.ckpt"
    assert load(result.best_checkpoint, model="probe_zero_shot").task == "mutex"
    assert set(result.metrics) == {"sim", "shifted"}


def test_runs_go_under_dataset_task_model_variant_seed(tree, tmp_path, monkeypatch):
    monkeypatch.setenv("TIMID_RUNS", str(tmp_path / "runs"))
    result = train(Run("synth", "mutex", seed=3, variant="release", **TINY, settings={"epochs": 1}),
                   data_root=tree, progress=False)
    assert result.out_dir == tmp_path / "runs" / "synth" / "mutex" / "timid" / "release" / "seed3"
    assert result.out_dir == Run("synth", "mutex", variant="release", seed=3).folder()
    saved = json.loads((result.out_dir / "metrics.json").read_text())
    assert (saved["model"], saved["variant"], saved["seed"]) == ("timid", "release", 3)


def test_checkpoint_of_another_model_or_task_is_named(tree, tmp_path):
    ckpt = train(Run("synth", "mutex", **TINY, settings={"epochs": 1}), out=tmp_path / "t",
                 data_root=tree, progress=False).best_checkpoint
    with pytest.raises(TimidError, match="a checkpoint of model 'timid', not 'lstm_ae'"):
        load(ckpt, model="lstm_ae")
    with pytest.raises(TimidError, match="trained for task 'mutex', not 'ordering'"):
        load(ckpt, task="ordering")


def test_unknown_setting_and_gpu_without_gpu_are_one_line_errors(tree, tmp_path, capsys):
    with pytest.raises(TimidError, match="model 'timid' has no setting 'momentum'"):
        train(Run("synth", "mutex", **TINY, settings={"momentum": 0.9}), out=tmp_path / "m",
              data_root=tree, progress=False)
    if torch.cuda.is_available():
        pytest.skip("this machine has a GPU")
    with pytest.raises(TimidError, match="--accelerator gpu: no GPU is available"):
        train(Run("synth", "mutex", **TINY), out=tmp_path / "g", data_root=tree,
              hardware=Hardware("gpu"), progress=False)
    code = main(["train", "--dataset", "synth", "--task", "mutex", "--profile", "tiny",
                 "--data-root", str(tree), "--accelerator", "gpu", "--out", str(tmp_path / "c")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "no GPU is available" in err[0]


def test_cli_model_choices_come_from_the_registry(capsys):
    with pytest.raises(SystemExit):
        main(["train", "--task", "mutex", "--model", "nothing"])
    assert "invalid choice: 'nothing' (choose from 'timid'" in capsys.readouterr().err


def test_validation_fuses_crops_as_test_does(tmp_path):
    """``val/bce`` is the MIL BCE of the sigmoid of the crops' mean logit, as test scores them
    (and as the authors' test fuses crops: ``torch.mean(logits, 0)``, then the sigmoid)."""
    make_feature_tree(tmp_path, dim=16, text_dim=8, crops=3)
    result = train(Run("synth", "mutex", **TINY, settings={"epochs": 1}), out=tmp_path / "crops",
                   data_root=tmp_path, progress=False)
    logged = pd.read_csv(result.out_dir / "logs" / "version_0" / "metrics.csv")["val/bce"].dropna()
    module = load(result.out_dir / "checkpoints" / "last.ckpt")
    from timid.data import load_training_data

    data = load_training_data("synth", "mutex", BACKBONE, ENCODER, tmp_path)
    losses = []
    for item in data.val:
        crops = torch.as_tensor(item.load_features())
        with torch.no_grad():
            logits = module(crops, torch.full((3,), crops.shape[1])).logits.numpy()
        probs = 1 / (1 + np.exp(-logits.mean(0)))
        np.testing.assert_allclose(module.score_video(item), probs, rtol=1e-5)
        ranked = np.sort(probs)[::-1]
        pooled = ranked[:topk_count(len(probs))].mean() if item.label else ranked[0]
        y = item.label
        losses.append(-(y * np.log(pooled) + (1 - y) * np.log(1 - pooled)))
    assert logged.iloc[-1] == pytest.approx(np.mean(losses), rel=1e-4)


def _another(value, name):
    """A valid value of the field ``name`` other than its default ``value``."""
    others = {"select": "best", "smoothing": "fixed", "schedule_period": 70, "max_restarts": 9,
              "patience": 7}
    if name in others:
        return others[name]
    if isinstance(value, bool):
        return not value
    return value * 2 if isinstance(value, int) else value / 2


@pytest.mark.parametrize("name", ["timid", "lstm_ae", "pel4vad"])
def test_every_setting_reaches_the_network_or_the_recipe(name):
    """Each field of a model's profile section, changed alone, lands in the module's network
    config or its recipe and changes nothing else (``variant`` is the engine's argument)."""
    from dataclasses import asdict, replace

    from timid.data import LoadedVideo, TrainingData
    from timid.profiles import get_profile

    rng = np.random.default_rng(0)
    items = [LoadedVideo(f"v{i}", i % 2, rng.normal(size=(1, 5, 12)).astype(np.float32))
             for i in range(4)]
    data = TrainingData("d", "mutex", items, items, {}, rng.normal(size=(2, 6)).astype(np.float32))
    cls = get_model(name)
    settings = cls.settings(get_profile("default"))

    def built(values):
        module = cls.from_data(data, replace(settings, **values), MODELS[name].variants[0])
        return asdict(module.config), asdict(module.recipe)

    default = built({})
    assert default[0]["feature_dim"] == 12
    for field, value in asdict(settings).items():
        if field == "variant":
            continue
        changed = _another(value, field)
        assert any(field in part for part in default), field
        assert built({field: changed}) == tuple(part | {field: changed} if field in part else part
                                                for part in default), field
