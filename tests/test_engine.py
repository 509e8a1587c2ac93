"""The engine: training, checkpoints, resume, evaluation and their CLI, on synthetic features."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch
from test_data import BACKBONE, ENCODER, make_feature_tree

from timid import paths
from timid.cli import main
from timid.data import load_training_data
from timid.devices import torch_threads
from timid.engine import Run, evaluate, load, train
from timid.errors import TimidError

TINY = dict(profile="tiny", backbone=BACKBONE, prompt_encoder=ENCODER)  # Run fields


def run(tmp_path, name, **settings):
    return train(Run("synth", "mutex", **TINY, settings=settings), out=tmp_path / name,
                 data_root=tmp_path, progress=False)


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    root = tmp_path_factory.mktemp("lit")
    make_feature_tree(root, dim=16, text_dim=8)
    return root, run(root, "run", epochs=3)


def test_training_writes_checkpoints_logs_and_metrics(trained):
    root, result = trained
    assert result.best_checkpoint == result.out_dir / "checkpoints" / "best.ckpt"
    assert (result.out_dir / "checkpoints" / "last.ckpt").is_file()
    log = pd.read_csv(result.out_dir / "logs" / "version_0" / "metrics.csv")
    assert {"train/loss", "train/bce", "train/contrastive", "val/bce", "val/video_auc"} <= set(log)
    assert sorted(log["epoch"].unique()) == [0, 1, 2]
    saved = json.loads((result.out_dir / "metrics.json").read_text())
    assert set(saved["test"]) == {"sim", "shifted"}
    for metrics in result.metrics.values():
        assert {"AP", "AR", "F1", "pr_auc", "roc_auc", "video_roc_auc", "inference_seconds"} <= set(metrics)
        assert 0 <= metrics["AP"] <= 1 and metrics["inference_seconds"] > 0


def validation_log(result) -> pd.DataFrame:
    """One row per epoch: its validation metrics."""
    log = pd.read_csv(result.out_dir / "logs" / "version_0" / "metrics.csv")
    return log.dropna(subset=["val/bce"]).groupby("epoch").first().reset_index()


def test_best_checkpoint_is_the_highest_validation_auc_ties_to_the_lower_bce(trained):
    root, result = trained
    log = validation_log(result)
    assert len(log) == 3
    expected = log["val/video_auc"] - 1e-4 * log["val/bce"].clip(upper=1.0)
    np.testing.assert_allclose(log["val/rank"], expected, rtol=0, atol=1e-6)
    order = log.sort_values(["val/video_auc", "val/bce"], ascending=[False, True], kind="stable")
    assert torch.load(result.best_checkpoint, weights_only=False)["epoch"] == int(order["epoch"].iloc[0])


def test_select_best_keeps_the_lowest_validation_bce(trained, tmp_path):
    root, _ = trained
    result = train(Run("synth", "mutex", **TINY, settings={"epochs": 3, "select": "best"}),
                   out=tmp_path / "bce", data_root=root, progress=False)
    log = validation_log(result)
    best_epoch = int(log.loc[log["val/bce"].idxmin(), "epoch"])
    assert torch.load(result.best_checkpoint, weights_only=False)["epoch"] == best_epoch


def test_checkpoint_carries_what_prediction_needs(trained):
    root, result = trained
    module = load(result.best_checkpoint)
    prompts = np.load(paths.prompt_feature_path("synth", ENCODER, "mutex", root))
    np.testing.assert_array_equal(module.prompts.numpy(), prompts)
    hp = module.hparams
    assert (hp.task, hp.dataset, hp.variant) == ("mutex", "synth", "full")
    assert (module.config.feature_dim, module.config.text_dim) == (16, 8)
    assert hp.feature_meta["backbone"] == BACKBONE and hp.prompt_encoder == ENCODER
    assert module.recipe.lr == 1e-3 and module.recipe.epochs == 3
    assert torch.load(result.best_checkpoint, weights_only=False)["timid_model"] == "timid"


def test_same_seed_same_metrics(trained, tmp_path):
    root, result = trained
    again = train(Run("synth", "mutex", **TINY, settings={"epochs": 3}), out=tmp_path / "again",
                  data_root=root, progress=False)
    for domain, metrics in result.metrics.items():
        for name, value in metrics.items():
            if name != "inference_seconds":
                assert again.metrics[domain][name] == pytest.approx(value, nan_ok=True), name


def test_a_features_model_trains_and_scores_on_one_thread_whatever_the_caller_s_count(
        trained, tmp_path, monkeypatch):
    import timid.engine as engine

    root, result = trained
    seen = []
    fit = engine._fit
    monkeypatch.setattr(engine, "_fit", lambda *a, **k: seen.append(torch.get_num_threads())
                        or fit(*a, **k))
    with torch_threads(2):
        again = train(Run("synth", "mutex", **TINY, settings={"epochs": 3}),
                      out=tmp_path / "two", data_root=root, progress=False)
        assert torch.get_num_threads() == 2  # the caller's count is put back
    assert seen == [engine.FEATURES_THREADS] == [1]
    assert again.metrics["sim"]["F1"] == pytest.approx(result.metrics["sim"]["F1"], nan_ok=True)


def test_a_run_records_its_checkpoint_relative_to_its_folder_and_survives_a_move(trained, tmp_path,
                                                                                 monkeypatch):
    root, result = trained
    monkeypatch.chdir(tmp_path)
    again = train(Run("synth", "mutex", **TINY, settings={"epochs": 3}), out="relative/run",
                  data_root=root, progress=False)
    assert again.out_dir == tmp_path / "relative" / "run"
    assert again.best_checkpoint.is_absolute() and again.best_checkpoint.is_file()
    recorded = json.loads((tmp_path / "relative" / "run" / "metrics.json").read_text())["checkpoint"]
    assert recorded == str(again.best_checkpoint.relative_to(again.out_dir))  # no machine path
    (tmp_path / "relative").rename(tmp_path / "moved")
    read_back = train(Run("synth", "mutex", **TINY, settings={"epochs": 3}), out="moved/run",
                      data_root=root, existing="resume", progress=False)
    assert read_back.already_finished and read_back.best_checkpoint == tmp_path / "moved" / "run" / recorded
    assert read_back.best_checkpoint.is_file()


def test_model_learns_the_planted_signal(tmp_path):
    make_feature_tree(tmp_path, dim=32, text_dim=8, per_split={"train": 12, "val": 4, "test": 6})
    result = run(tmp_path, "learn", epochs=25)
    assert result.metrics["sim"]["roc_auc"] > 0.85
    assert result.metrics["sim"]["video_roc_auc"] > 0.85


def test_existing_run_needs_resume_and_a_finished_run_is_not_retrained(trained, tmp_path):
    """Killed runs continue (tests/test_resume.py); a finished one is left as it is."""
    root, result = trained
    with pytest.raises(TimidError, match="pass --resume"):
        train(Run("synth", "mutex", **TINY, settings={"epochs": 3}), out=result.out_dir,
              data_root=root, progress=False)
    first = train(Run("synth", "mutex", **TINY, settings={"epochs": 2}), out=tmp_path / "r",
                  data_root=root, progress=False)
    last = first.out_dir / "checkpoints" / "last.ckpt"
    assert torch.load(last, weights_only=False)["epoch"] == 1
    before = last.read_bytes()
    resumed = train(Run("synth", "mutex", **TINY, settings={"epochs": 4}), out=tmp_path / "r",
                    data_root=root, existing="resume", progress=False)
    assert resumed.already_finished and resumed.metrics == first.metrics
    assert last.read_bytes() == before


def test_evaluate_matches_training_metrics_and_writes_json(trained, tmp_path):
    root, result = trained
    out = tmp_path / "eval.json"
    metrics = evaluate(result.best_checkpoint, "synth", data_root=root, out=out)
    assert metrics["sim"]["AP"] == pytest.approx(result.metrics["sim"]["AP"])
    assert json.loads(out.read_text())["test"]["shifted"]["F1"] == pytest.approx(metrics["shifted"]["F1"])
    assert set(evaluate(result.best_checkpoint, "synth", "shifted", root)) == {"shifted"}


def test_cli_evaluate_prints_metrics(trained, capsys, tmp_path):
    root, result = trained
    code = main(["evaluate", "--ckpt", str(result.best_checkpoint), "--dataset", "synth",
                 "--domain", "sim", "--data-root", str(root), "--out", str(tmp_path / "m.json")])
    assert code == 0
    assert json.loads(capsys.readouterr().out)["sim"]["videos"] == 4


def test_wrong_feature_dimension_for_checkpoint(trained, tmp_path):
    root, result = trained
    make_feature_tree(tmp_path, dim=20, text_dim=8)
    with pytest.raises(TimidError, match="expects dimension 16"):
        evaluate(result.best_checkpoint, "synth", data_root=tmp_path)


def test_unreadable_or_foreign_checkpoint(tmp_path, capsys):
    garbage = tmp_path / "garbage.ckpt"
    garbage.write_bytes(b"not a checkpoint")
    with pytest.raises(TimidError, match="garbage.ckpt: not a readable checkpoint"):
        load(garbage)
    foreign = tmp_path / "foreign.ckpt"
    torch.save({"state_dict": {"w": torch.zeros(1)}}, foreign)
    with pytest.raises(TimidError, match="foreign.ckpt: not a (readable )?timid checkpoint"):
        load(foreign)
    with pytest.raises(FileNotFoundError, match="missing.ckpt: checkpoint not found"):
        load(tmp_path / "missing.ckpt")
    assert main(["evaluate", "--ckpt", str(garbage), "--dataset", "synth"]) == 2
    assert "garbage.ckpt: not a readable checkpoint" in capsys.readouterr().err


def test_empty_test_split(trained, tmp_path):
    root, result = trained
    make_feature_tree(tmp_path, dim=16, text_dim=8, per_split={"train": 2, "val": 2})
    manifest = json.loads(paths.manifest_path("synth", tmp_path).read_text())
    manifest["episodes"] = [ep for ep in manifest["episodes"] if ep["split"] != "test"]
    paths.manifest_path("synth", tmp_path).write_text(json.dumps(manifest))
    with pytest.raises(TimidError, match="test split of task 'mutex' is empty"):
        evaluate(result.best_checkpoint, "synth", data_root=tmp_path)


def test_unknown_task_and_variant(tmp_path):
    with pytest.raises(TimidError, match="unknown task 'bridge'"):
        train(Run("synth", "bridge", **TINY), out=tmp_path / "x", data_root=tmp_path,
              progress=False)
    make_feature_tree(tmp_path)
    with pytest.raises(TimidError, match="unknown variant 'both' of model 'timid'"):
        train(Run("synth", "mutex", variant="both", **TINY), out=tmp_path / "y",
              data_root=tmp_path, progress=False)


@pytest.mark.parametrize("variant", ["semantic_only", "temporal_only", "release"])
def test_ablation_variants_train(trained, tmp_path, variant):
    root, _ = trained
    result = train(Run("synth", "mutex", variant=variant, **TINY, settings={"epochs": 1}),
                   out=tmp_path / variant, data_root=root, progress=False)
    assert load(result.best_checkpoint).hparams.variant == variant


def test_training_figures_and_tables(trained):
    import matplotlib

    matplotlib.use("Agg")
    from timid.engine import domain_test_sets, evaluate_tests
    from timid.viz.scores import pick_videos, plot_video_scores
    from timid.viz.training import metrics_table, plot_training_curves, read_training_log

    root, result = trained
    log = read_training_log(result.out_dir)
    assert log["epoch"].tolist() == [0, 1, 2] and log[["train/loss", "val/bce"]].notna().all().all()
    assert len(plot_training_curves(log).axes) == 2
    table = metrics_table(result.metrics)
    assert table.loc["sim", "AP (%)"] == pytest.approx(100 * result.metrics["sim"]["AP"])
    assert table.loc["sim", "video ROC-AUC (%)"] == pytest.approx(
        100 * result.metrics["sim"]["video_roc_auc"])
    module = load(result.best_checkpoint)
    _, scored = evaluate_tests(module, domain_test_sets(module, "synth", data_root=root))
    chosen = pick_videos(scored["sim"], 3)
    assert [v.label for v in chosen] == [1, 1, 0]
    assert len(plot_video_scores(chosen, fps=16).axes) == 3
    with pytest.raises(FileNotFoundError, match="no CSV logs"):
        read_training_log(root / "nothing")


def test_training_and_evaluating_on_the_release(tmp_path):
    from test_data import make_release_tree

    make_release_tree(tmp_path)
    result = train(Run("release:mutex", "mutex", **TINY, settings={"epochs": 1}),
                   out=tmp_path / "rel", data_root=tmp_path, progress=False)
    assert result.metrics["sim"]["videos"] == 4
    module = load(result.best_checkpoint)
    assert module.config.feature_dim == 1024 and module.config.text_dim == 512
    metrics = evaluate(result.best_checkpoint, "release:mutex", data_root=tmp_path)
    assert metrics["sim"]["F1"] == pytest.approx(result.metrics["sim"]["F1"])


def test_checkpoint_standardises_features_with_training_statistics(trained):
    root, result = trained
    module = load(result.best_checkpoint)
    data = load_training_data("synth", "mutex", BACKBONE, ENCODER, root, 0)
    rows = np.concatenate([item.load_features().reshape(-1, 16) for item in data.train])
    np.testing.assert_allclose(module.feature_mean.numpy(), rows.mean(0), rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(module.feature_std.numpy(), rows.std(0), rtol=1e-3, atol=1e-5)
    features = torch.as_tensor(rows[None, :8])
    lengths = torch.tensor([8])
    standardised = (features - module.feature_mean) / module.feature_std
    expected = module.model(standardised, lengths, module.prompts).logits
    torch.testing.assert_close(module(features, lengths).logits, expected)


def test_a_run_is_one_value_split_from_flat_options_and_existing_is_checked(tmp_path):
    run = Run.from_options("synth", "mutex", {"backbone": BACKBONE, "epochs": 2, "lr": 0.1},
                           seed=4, profile="tiny")
    assert (run.backbone, run.prompt_encoder, run.settings) == (BACKBONE, None, {"epochs": 2, "lr": 0.1})
    assert run.folder(tmp_path) == tmp_path / "synth" / "mutex" / "timid" / "full" / "seed4"
    with pytest.raises(TimidError, match="unknown variant 'both'"):
        Run("synth", "mutex", variant="both").folder(tmp_path)
    with pytest.raises(TimidError, match=r"unknown existing='overwrite' \(choose from: refuse, resume, replace\)"):
        train(run, out=tmp_path / "x", data_root=tmp_path, existing="overwrite")


def test_the_cli_takes_resume_or_force_not_both(tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["train", "--task", "mutex", "--resume", "--force", "--out", str(tmp_path)])
    assert "not allowed with argument --resume" in capsys.readouterr().err


def state_of(checkpoint) -> dict[str, bytes]:
    state = torch.load(checkpoint, map_location="cpu", weights_only=False)["state_dict"]
    return {key: value.numpy().tobytes() for key, value in state.items()}


def test_restarts_keep_a_run_sufficient_on_validation_and_resume(trained, tmp_path):
    root, _ = trained
    settings = {"epochs": 2, "restarts": 3, "sufficient": 0.5}
    result = train(Run("synth", "mutex", **TINY, seed=1, settings=settings),
                   out=tmp_path / "restarts", data_root=root, progress=False)
    record = json.loads((result.out_dir / "restarts.json").read_text())
    readings = record["restarts"]
    assert [r["seed"] for r in readings] == [3, 4, 5]  # seed * restarts + k
    sufficient = [r for r in readings if r["val_sufficiency"] >= 0.5]
    best = min(sufficient, key=lambda r: (r["val_flagged"], r["restart"])) if sufficient else \
        max(readings, key=lambda r: (r["val_sufficiency"], -r["val_flagged"], -r["restart"]))
    assert record["chosen"] == best["restart"]
    kept = result.out_dir / best["checkpoint"]
    assert state_of(result.best_checkpoint) == state_of(kept)
    chosen_log = kept.parents[1] / "logs" / "version_0" / "metrics.csv"
    assert (result.out_dir / "logs" / "version_0" / "metrics.csv").read_bytes() == chosen_log.read_bytes()
    # restart k is the plain run of its seed
    plain = train(Run("synth", "mutex", **TINY, seed=4, settings={"epochs": 2}),
                  out=tmp_path / "seed4", data_root=root, progress=False)
    assert state_of(result.out_dir / "restarts" / "1" / "checkpoints" / "best.ckpt") == \
        state_of(plain.best_checkpoint)
    # a finished restart is read back, not trained again
    (result.out_dir / "metrics.json").unlink()
    (result.out_dir / "restarts.json").unlink()
    again = train(Run("synth", "mutex", **TINY, seed=1, settings=settings),
                  out=tmp_path / "restarts", data_root=root, progress=False, existing="resume")
    assert again.train_seconds == 0 and json.loads(
        (result.out_dir / "restarts.json").read_text()) == record
    def scores(metrics):
        return {d: {k: v for k, v in m.items() if k != "inference_seconds"} for d, m in metrics.items()}
    assert scores(again.metrics) == scores(result.metrics)


def test_restarts_must_be_at_least_one(trained, tmp_path):
    root, _ = trained
    with pytest.raises(ValueError, match="restarts must be at least 1"):
        train(Run("synth", "mutex", **TINY, settings={"restarts": 0}), out=tmp_path / "r0",
              data_root=root, progress=False)
    with pytest.raises(ValueError, match=r"sufficient must be in \(0, 1\]"):
        train(Run("synth", "mutex", **TINY, settings={"sufficient": 0.0}), out=tmp_path / "s0",
              data_root=root, progress=False)
    with pytest.raises(ValueError, match="patience must be at least 1"):
        train(Run("synth", "mutex", **TINY, settings={"patience": 0}), out=tmp_path / "p0",
              data_root=root, progress=False)
    with pytest.raises(ValueError, match="patience stops on the select metric"):
        train(Run("synth", "mutex", **TINY, settings={"patience": 3, "select": "last"}),
              out=tmp_path / "pl", data_root=root, progress=False)
    with pytest.raises(ValueError, match=r"max_restarts must be at least restarts \(3\)"):
        train(Run("synth", "mutex", **TINY, settings={"restarts": 3, "max_restarts": 2}),
              out=tmp_path / "r2", data_root=root, progress=False)


@pytest.mark.parametrize("readings, sufficient, count, chosen", [
    ([0.6], 0.5, 1, 0), ([0.0, 0.2, 0.9], 0.5, 3, 2), ([0.1, 0.4, 0.3], 0.5, 3, 1),
    ([0.6, 0.95], 0.9, 2, 1), ([0.6, 0.8, 0.7], 0.9, 3, 1)])
def test_more_restarts_only_while_none_is_sufficient(trained, tmp_path, monkeypatch, readings,
                                                     sufficient, count, chosen):
    import timid.evidence

    root, _ = trained
    given = iter(readings)
    monkeypatch.setattr(timid.evidence, "evidence_sufficiency", lambda *args: next(given))
    result = train(Run("synth", "mutex", **TINY, seed=2,
                       settings={"epochs": 1, "restarts": 1, "max_restarts": 3,
                                 "sufficient": sufficient}),
                   out=tmp_path / "more", data_root=root, progress=False, test=False)
    record = json.loads((result.out_dir / "restarts.json").read_text())
    assert [r["seed"] for r in record["restarts"]] == [6, 7, 8][:count]  # seed * 3 + k
    assert record["chosen"] == chosen


def test_of_restarts_as_sufficient_the_one_flagging_less_is_kept(trained, tmp_path, monkeypatch):
    import timid.evidence

    root, _ = trained
    shares = iter([0.5, 0.2, 0.3])
    monkeypatch.setattr(timid.evidence, "evidence_sufficiency", lambda *args: 1.0)
    monkeypatch.setattr(timid.evidence, "flagged_share", lambda *args: next(shares))
    result = train(Run("synth", "mutex", **TINY, settings={"epochs": 1, "restarts": 3}),
                   out=tmp_path / "concise", data_root=root, progress=False, test=False)
    record = json.loads((result.out_dir / "restarts.json").read_text())
    assert [r["val_flagged"] for r in record["restarts"]] == [0.5, 0.2, 0.3]
    assert record["chosen"] == 1


def test_of_restarts_sufficient_for_the_bar_the_least_flagging_is_kept(trained, tmp_path,
                                                                        monkeypatch):
    import timid.evidence

    root, _ = trained
    sufficiency, shares = iter([1.0, 0.6, 0.3]), iter([0.5, 0.2, 0.1])
    monkeypatch.setattr(timid.evidence, "evidence_sufficiency", lambda *args: next(sufficiency))
    monkeypatch.setattr(timid.evidence, "flagged_share", lambda *args: next(shares))
    result = train(Run("synth", "mutex", **TINY, settings={"epochs": 1, "restarts": 3,
                                                          "sufficient": 0.5}),
                   out=tmp_path / "bar", data_root=root, progress=False, test=False)
    # the most sufficient flags half of each video, the least flagging is not sufficient
    assert json.loads((result.out_dir / "restarts.json").read_text())["chosen"] == 1


def metrics_rows(run_dir) -> pd.DataFrame:
    log = pd.read_csv(Path(run_dir) / "logs" / "version_0" / "metrics.csv")
    return log.dropna(subset=["val/rank"]).groupby("epoch")["val/rank"].last()


def test_patience_stops_once_the_kept_metric_has_not_improved_for_that_many_epochs(trained,
                                                                                   tmp_path):
    root, _ = trained
    full = train(Run("synth", "mutex", **TINY, seed=5, settings={"epochs": 8}),
                 out=tmp_path / "full", data_root=root, progress=False, test=False)
    stopped = train(Run("synth", "mutex", **TINY, seed=5, settings={"epochs": 8, "patience": 1}),
                    out=tmp_path / "stopped", data_root=root, progress=False, test=False)
    ranks = metrics_rows(full.out_dir)
    best, stop = -np.inf, len(ranks) - 1
    for epoch, rank in ranks.items():  # patience 1: the first epoch that is no strict improvement
        if rank <= best:
            stop = epoch
            break
        best = rank
    assert stop < len(ranks) - 1  # this seed stops early: the test reads a real stop
    kept = metrics_rows(stopped.out_dir)
    assert kept.index.tolist() == list(range(stop + 1))
    np.testing.assert_array_equal(kept.to_numpy(), ranks.to_numpy()[:stop + 1])  # the same epochs
    last_ckpt = torch.load(stopped.out_dir / "checkpoints" / "last.ckpt", weights_only=False)
    assert any(key.startswith("EarlyStopping") for key in last_ckpt["callbacks"])  # resumes stopping
    if ranks.to_numpy()[stop + 1:].max(initial=-np.inf) <= ranks.to_numpy()[:stop + 1].max():
        assert state_of(stopped.best_checkpoint) == state_of(full.best_checkpoint)


def test_flagged_share_is_the_mean_share_of_each_mistake_video_flagged():
    from types import SimpleNamespace

    from timid.evidence import flagged_share

    videos = [SimpleNamespace(label=1), SimpleNamespace(label=0), SimpleNamespace(label=1)]
    scores = [np.array([0.9, 0.1, 0.5, 0.2]), np.array([1.0, 1.0]), np.array([0.0, 0.7])]
    assert flagged_share(videos, scores) == pytest.approx((2 / 4 + 1 / 2) / 2)
    with pytest.raises(ValueError, match="no mistake video"):
        flagged_share(videos[1:2], scores[1:2])


def test_a_release_variant_trains_once_whatever_the_profile_s_restarts(trained, tmp_path):
    root, _ = trained
    result = train(Run("synth", "mutex", **TINY, variant="release",
                       settings={"epochs": 1, "restarts": 3}),
                   out=tmp_path / "release", data_root=root, progress=False, test=False)
    assert not (result.out_dir / "restarts").exists()
    assert result.best_checkpoint == result.out_dir / "checkpoints" / "best.ckpt"
