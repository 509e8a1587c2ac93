"""The baselines as plug-in models: trained, reloaded, evaluated and run by the engine and the CLI.

LSTM auto-encoder and PEL4VAD on synthetic features with a planted signal;
Qwen2.5-VL (zero-shot and LoRA) on a tiny randomly initialised Qwen2.5-VL
configuration over small video files.
"""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
import torch
from test_data import BACKBONE, ENCODER, make_feature_tree

from timid import paths
from timid.cli import main
from timid.data import feature_statistics, manifest_videos
from timid.engine import Run, evaluate, load, predict, train
from timid.errors import TimidError
from timid.manifest import load_manifest
from timid.models.lstm_ae.torch_model import reconstruction_error
from timid.models.qwen_vl.tiny import save_tiny_qwen

TINY = dict(profile="tiny", backbone=BACKBONE, prompt_encoder=ENCODER)  # Run fields
SPLITS = {"train": 12, "val": 4, "test": 6}


@pytest.fixture(scope="module")
def tree(tmp_path_factory):
    root = tmp_path_factory.mktemp("baselines")
    make_feature_tree(root, dim=32, text_dim=8, per_split=SPLITS)
    return root


@pytest.fixture(scope="module")
def lstm_ae(tree):
    return train(Run("synth", "mutex", model="lstm_ae", **TINY, settings={"epochs": 15}),
                 out=tree / "runs" / "lstm_ae", data_root=tree, progress=False)


@pytest.fixture(scope="module")
def pel4vad(tree):
    return train(Run("synth", "mutex", model="pel4vad", **TINY, settings={"epochs": 30}),
                 out=tree / "runs" / "pel4vad", data_root=tree, progress=False)


def test_lstm_ae_learns_from_normal_training_videos_only(tree, lstm_ae):
    module = load(lstm_ae.best_checkpoint, model="lstm_ae", task="mutex")
    normal = [i for i in manifest_videos("synth", "mutex", "train", BACKBONE, tree) if i.label == 0]
    mean, std = feature_statistics(normal)
    np.testing.assert_allclose(module.feature_mean.numpy(), mean, rtol=1e-6)
    np.testing.assert_allclose(module.feature_std.numpy(), std, rtol=1e-6)


def test_lstm_ae_is_calibrated_on_the_normal_validation_videos(tree, lstm_ae):
    module = load(lstm_ae.best_checkpoint)
    errors = []
    for item in manifest_videos("synth", "mutex", "val", BACKBONE, tree):
        if item.label == 0:
            x = module.standardise(torch.as_tensor(item.load_features()))
            lengths = torch.tensor([x.shape[1]])
            with torch.no_grad():
                errors.append(reconstruction_error(x, module.model(x, lengths), lengths)[0])
    logs = np.log(torch.cat(errors).double().numpy())
    np.testing.assert_allclose(module.calibration.numpy(), [logs.mean(), logs.std()], rtol=1e-5)


def test_lstm_ae_flags_the_planted_signal(lstm_ae):
    metrics = lstm_ae.metrics["sim"]
    assert metrics["roc_auc"] > 0.85
    assert {"AP", "AR", "F1", "pr_auc", "roc_auc", "inference_seconds"} <= set(metrics)


def test_pel4vad_learns_the_planted_signal(pel4vad):
    assert pel4vad.metrics["sim"]["roc_auc"] > 0.85
    assert pel4vad.metrics["sim"]["video_roc_auc"] > 0.85
    saved = json.loads((pel4vad.out_dir / "metrics.json").read_text())
    assert saved["model"] == "pel4vad" and set(saved["test"]) == {"sim", "shifted"}


def test_pel4vad_checkpoint_keeps_prompts_and_scores_smoothed(tree, pel4vad):
    module = load(pel4vad.best_checkpoint)
    prompts = np.load(paths.prompt_feature_path("synth", ENCODER, "mutex", tree))
    np.testing.assert_array_equal(module.prompts.numpy(), prompts)
    item = manifest_videos("synth", "mutex", "test", BACKBONE, tree, "sim")[0]
    x = torch.as_tensor(item.load_features())
    with torch.no_grad():
        raw = module(x, torch.tensor([x.shape[1]])).probabilities[0].numpy()
    kappa = module.config.kappa
    padded = np.concatenate([raw, np.zeros(kappa - 1)])
    expected = np.array([padded[t:t + kappa].mean() for t in range(len(raw))])
    np.testing.assert_allclose(module.score_video(item), expected, rtol=1e-5, atol=1e-7)


def test_same_seed_same_metrics(tree, pel4vad, tmp_path):
    again = train(Run("synth", "mutex", model="pel4vad", **TINY, settings={"epochs": 30}),
                  out=tmp_path / "again", data_root=tree, progress=False)
    for name, value in pel4vad.metrics["sim"].items():
        if name != "inference_seconds":
            assert again.metrics["sim"][name] == pytest.approx(value, nan_ok=True), name


def test_a_checkpoint_of_another_model_is_named(pel4vad):
    with pytest.raises(TimidError, match="a checkpoint of model 'pel4vad', not 'lstm_ae'"):
        load(pel4vad.best_checkpoint, model="lstm_ae")


def test_cli_trains_and_evaluates_a_baseline(tree, tmp_path, capsys):
    out = tmp_path / "cli"
    assert main(["train", "--model", "lstm_ae", "--dataset", "synth", "--task", "mutex",
                 "--profile", "tiny", "--data-root", str(tree), "--backbone", BACKBONE,
                 "--prompt-encoder", ENCODER, "--epochs", "2", "--out", str(out)]) == 0
    capsys.readouterr()
    assert main(["evaluate", "--ckpt", str(out / "checkpoints" / "best.ckpt"), "--dataset", "synth",
                 "--data-root", str(tree), "--domain", "sim"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert set(printed) == {"sim"} and 0 <= printed["sim"]["AP"] <= 1


# -- Qwen2.5-VL on a tiny random configuration --------------------------------------------------
def write_videos(root, size: int = 56) -> None:
    """An mp4 per (episode, view) of the synthetic manifest, as long as its frame labels."""
    rng = np.random.default_rng(0)
    for ep in load_manifest("synth", root).episodes:
        for view in ep.views:
            path = paths.video_path("synth", ep.id, view, root)
            path.parent.mkdir(parents=True, exist_ok=True)
            writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), ep.fps,
                                     (size, size))
            for _ in range(ep.n_frames):
                writer.write(rng.integers(0, 256, (size, size, 3), dtype=np.uint8))
            writer.release()


@pytest.fixture(scope="module")
def qwen_tree(tmp_path_factory):
    root = tmp_path_factory.mktemp("qwen")
    make_feature_tree(root, dim=8, text_dim=8, per_split={"train": 2, "val": 2, "test": 2})
    write_videos(root)
    return root, save_tiny_qwen(root / "tiny-qwen")


def qwen(root, weights, variant, out):
    settings = {"weights": str(weights), "frames_per_segment": 2, "frame_size": 56}
    return train(Run("synth", "mutex", model="qwen2_5_vl", variant=variant, **TINY, settings=settings),
                 out=out, data_root=root, progress=False)


def test_qwen_zero_shot_tiny_random_config_end_to_end(qwen_tree, tmp_path):
    root, weights = qwen_tree
    result = qwen(root, weights, "zero_shot", tmp_path / "zero")
    assert not list(result.out_dir.rglob("metrics.csv"))  # no epoch ran
    checkpoint = torch.load(result.best_checkpoint, weights_only=False)
    assert checkpoint["state_dict"] == {}  # nothing trained: the weights come from their folder
    metrics = evaluate(result.best_checkpoint, "synth", "sim", root)
    assert metrics["sim"]["videos"] == 2 and metrics["sim"]["inference_seconds"] > 0
    assert metrics["sim"]["AP"] == pytest.approx(result.metrics["sim"]["AP"])


def test_qwen_finetuned_tiny_random_config_trains_only_lora(qwen_tree, tmp_path):
    root, weights = qwen_tree
    result = qwen(root, weights, "finetuned", tmp_path / "ft")
    state = torch.load(result.best_checkpoint, weights_only=False)["state_dict"]
    assert state and all("lora_" in name for name in state)
    assert any(name.endswith("lora_B.default.weight") and value.abs().sum() > 0
               for name, value in state.items())  # LoRA's B starts at zero: it has trained
    module = load(result.best_checkpoint)
    item = manifest_videos("synth", "mutex", "test", BACKBONE, root, "sim")[0]
    scores = module.score_video(item)
    assert scores.shape == (len(item.load_features()[0]),) and ((0 < scores) & (scores < 1)).all()
    video = paths.video_path("synth", item.key.split("__")[0], "top", root)
    prediction = predict(video, result.best_checkpoint, task="mutex")
    np.testing.assert_allclose(prediction.frame_probabilities[::16], scores, rtol=1e-5)


def test_qwen_without_weights_says_so(qwen_tree, tmp_path):
    root, _ = qwen_tree
    with pytest.raises(TimidError, match="not in the Hugging Face cache"):
        train(Run("synth", "mutex", model="qwen2_5_vl", **TINY, settings={"weights": "nobody/no-such-model-here"}),
              out=tmp_path / "none", data_root=root, progress=False)


def test_the_7b_qwen_rows_are_not_measured_without_its_weights():
    from timid.experiments import chapters

    cells, not_measured = chapters.comparison("tiny")
    assert "qwen2_5_vl" not in {c.model for c in cells}
    rows = not_measured[not_measured["model"] == "qwen2_5_vl"]
    assert list(rows["variant"]) == ["zero_shot", "finetuned"]
    assert all(r.startswith("not measured:") and "Qwen/Qwen2.5-VL-7B-Instruct" in r
               for r in rows["reason"])
    assert {"lstm_ae", "pel4vad"} <= {c.model for c in cells}
