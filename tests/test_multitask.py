"""One model for several tasks: task keys, the data of a several-task run, per-video prompts,
per-task and overall metrics, leave-one-task-out, and the CLI, on synthetic features."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from test_data import BACKBONE, ENCODER, make_feature_tree

from timid import paths, tasksets
from timid.cli import main
from timid.data import LoadedVideo, load_training_data
from timid.engine import Run, evaluate, load, scoring_task, train
from timid.errors import TimidError

TINY = dict(profile="tiny", backbone=BACKBONE, prompt_encoder=ENCODER)  # Run fields
TASKS = ("mutex", "ordering")


# -- task keys ------------------------------------------------------------------------------------
@pytest.mark.parametrize("task, hold_out, train_on, test_on, key", [
    ("mutex", None, ("mutex",), ("mutex",), "mutex"),
    ("all", None, TASKS, TASKS, "all"),
    ("ordering,mutex", None, TASKS, TASKS, "all"),
    ("mutex+ordering", None, TASKS, TASKS, "all"),
    ("all", "ordering", ("mutex",), ("ordering",), "all-but-ordering"),
    ("all", "mutex", ("ordering",), ("mutex",), "all-but-mutex"),
])
def test_task_keys_name_what_is_trained_and_tested(task, hold_out, train_on, test_on, key):
    selection = tasksets.select(task, hold_out, available=TASKS)  # all: the dataset's tasks
    assert (selection.train, selection.test, selection.key) == (train_on, test_on, key)
    assert tasksets.parse(key, TASKS) == selection
    assert selection.held_out == hold_out
    assert selection.single == ("mutex" if key == "mutex" else None)


@pytest.mark.parametrize("task, hold_out, message", [
    ("lion", None, "unknown task 'lion'"),
    ("mutex,", None, "empty task name"),
    ("mutex+mutex", None, "named twice"),
    ("mutex", "ordering", "not among the tasks of --task 'mutex'"),
    ("mutex", "mutex", "leaves no task to train on"),
])
def test_bad_task_keys_are_one_line_errors(task, hold_out, message):
    with pytest.raises(TimidError, match=message):
        tasksets.select(task, hold_out)


# -- data -----------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def root(tmp_path_factory):
    root = tmp_path_factory.mktemp("multi")
    make_feature_tree(root, tasks=TASKS, dim=16, text_dim=8)
    return root


def test_several_tasks_pool_their_videos_and_keep_each_task_and_its_prompts(root):
    data = load_training_data("synth", "all", BACKBONE, ENCODER, root)
    assert data.task == "all"
    # 8 train and 4 val executions per task (make_feature_tree), one view
    assert sorted(i.task for i in data.train) == ["mutex"] * 8 + ["ordering"] * 8
    assert sorted(i.task for i in data.val) == ["mutex"] * 4 + ["ordering"] * 4
    assert all(i.key.startswith(i.task) for i in data.train + data.val)
    assert set(data.tests) == {"sim/mutex", "sim/ordering", "shifted/mutex", "shifted/ordering"}
    assert all(i.task == "ordering" for i in data.tests["shifted/ordering"])
    for task in TASKS:
        expected = np.load(paths.prompt_feature_path("synth", ENCODER, task, root))
        np.testing.assert_array_equal(data.task_prompts[task], expected)


def test_leave_one_task_out_never_trains_on_the_held_out_task(root):
    data = load_training_data("synth", "all-but-ordering", BACKBONE, ENCODER, root)
    assert {i.task for i in data.train + data.val} == {"mutex"}
    assert set(data.tests) == {"sim/ordering", "shifted/ordering"}
    # its prompts are given (the only thing it knows of the held-out task)
    assert set(data.task_prompts) == {"mutex", "ordering"}


def test_one_task_data_is_as_before(root):
    data = load_training_data("synth", "mutex", BACKBONE, ENCODER, root)
    assert set(data.tests) == {"sim", "shifted"} and data.task_prompts == {}
    assert {i.task for i in data.train} == {"mutex"}


# -- the model ------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def all_run(root):
    return train(Run("synth", "all", **TINY, settings={"epochs": 2}), out=root / "all",
                 data_root=root, progress=False)


def test_each_video_is_read_with_its_own_tasks_prompts(root, all_run):
    module = load(all_run.best_checkpoint)
    assert module.prompt_tasks == TASKS
    features = np.random.default_rng(1).normal(size=(12, 16)).astype(np.float32)
    scored = {}
    for task in TASKS:
        pair = torch.as_tensor(np.load(paths.prompt_feature_path("synth", ENCODER, task, root)))
        x = (torch.as_tensor(features)[None] - module.feature_mean) / module.feature_std
        with torch.no_grad():
            logits = module.model(x, torch.tensor([12]), pair).logits[0]
        scored[task] = module.score_video(LoadedVideo("v", 0, features, task=task))
        np.testing.assert_allclose(scored[task], torch.sigmoid(logits).numpy(), rtol=1e-5,
                                   atol=1e-6)
    assert not np.allclose(scored["mutex"], scored["ordering"])
    with pytest.raises(TimidError, match="name its task"):
        module.score_video(LoadedVideo("v", 0, features))


def test_metrics_per_task_and_overall(all_run):
    metrics = all_run.metrics
    assert set(metrics) == {"sim", "shifted", "sim/mutex", "sim/ordering", "shifted/mutex",
                            "shifted/ordering"}
    for domain in ("sim", "shifted"):
        parts = [metrics[f"{domain}/{t}"] for t in TASKS]
        assert metrics[domain]["videos"] == sum(p["videos"] for p in parts)
        assert metrics[domain]["segments"] == sum(p["segments"] for p in parts)
        assert metrics[domain]["inference_seconds"] == pytest.approx(
            sum(p["inference_seconds"] for p in parts))
    assert metrics["sim/mutex"]["videos"] == 4 and metrics["shifted/ordering"]["videos"] == 2


def test_evaluate_reads_the_tasks_from_the_checkpoint(root, all_run):
    again = evaluate(all_run.best_checkpoint, "synth", data_root=root)
    assert set(again) == set(all_run.metrics)
    assert again["sim/ordering"]["AP"] == pytest.approx(all_run.metrics["sim/ordering"]["AP"])
    only = evaluate(all_run.best_checkpoint, "synth", domain="shifted", data_root=root)
    assert set(only) == {"shifted", "shifted/mutex", "shifted/ordering"}


def test_held_out_task_is_tested_alone_with_its_prompts(root):
    result = train(Run("synth", "all-but-ordering", **TINY, settings={"epochs": 1}),
                   out=root / "loo", data_root=root, progress=False)
    assert set(result.metrics) == {"sim/ordering", "shifted/ordering"}
    module = load(result.best_checkpoint)
    assert module.task == "all-but-ordering"
    ordering = np.load(paths.prompt_feature_path("synth", ENCODER, "ordering", root))
    np.testing.assert_array_equal(module.task_prompts[module.prompt_tasks.index("ordering")],
                                  ordering)
    assert load(result.best_checkpoint, task="ordering") is not None


def test_the_task_scored_is_the_checkpoints_own_and_a_model_of_several_asks_which(root, all_run):
    several = load(all_run.best_checkpoint)
    with pytest.raises(TimidError, match=r"several tasks \(mutex, ordering\); say which with --task"):
        scoring_task(several, all_run.best_checkpoint)
    assert scoring_task(several, all_run.best_checkpoint, "ordering") == "ordering"
    one = train(Run("synth", "mutex", **TINY, settings={"epochs": 1}), out=root / "one-task",
                data_root=root, progress=False)
    assert scoring_task(load(one.best_checkpoint), one.best_checkpoint) == "mutex"


def test_a_checkpoint_of_one_task_refuses_another(root):
    result = train(Run("synth", "mutex", **TINY, settings={"epochs": 1}), out=root / "one",
                   data_root=root, progress=False)
    assert not hasattr(load(result.best_checkpoint), "task_prompts")
    assert "prompt_tasks" not in load(result.best_checkpoint).hparams
    with pytest.raises(TimidError, match="trained for task 'mutex', not 'ordering'"):
        load(result.best_checkpoint, task="ordering")


def test_a_model_of_one_task_at_a_time_refuses_several(root, tmp_path):
    with pytest.raises(TimidError, match="lstm_ae.*learns one task at a time"):
        train(Run("synth", "all", model="lstm_ae", **TINY), out=tmp_path / "ae", data_root=root,
              progress=False)


def test_cli_trains_leave_one_task_out_into_its_key(root, capsys):
    code = main(["train", "--dataset", "synth", "--task", "all", "--hold-out", "mutex",
                 "--profile", "tiny", "--backbone", BACKBONE, "--prompt-encoder", ENCODER,
                 "--data-root", str(root), "--epochs", "1", "--out", str(root / "cli")])
    assert code == 0
    saved = json.loads((root / "cli" / "metrics.json").read_text())
    assert saved["task"] == "all-but-mutex" and set(saved["test"]) == {"sim/mutex",
                                                                       "shifted/mutex"}
    again = main(["train", "--dataset", "synth", "--task", "all-but-mutex", "--profile", "tiny",
                  "--backbone", BACKBONE, "--prompt-encoder", ENCODER, "--data-root", str(root),
                  "--out", str(root / "cli"), "--resume"])
    assert again == 0 and "already finished" in capsys.readouterr().out
    assert main(["train", "--task", "mutex", "--hold-out", "ordering", "--profile", "tiny",
                 "--data-root", str(root)]) == 2
    assert "not among the tasks of --task 'mutex'" in capsys.readouterr().err


# -- a leave-one-task-out run that has a one-task twin ---------------------------------------------
@pytest.fixture(scope="module")
def twins(root):
    """``all-but-ordering`` trained for real, and its twin ``mutex``, with the same seed."""
    runs = {key: train(Run("synth", key, seed=3, **TINY, settings={"epochs": 2}),
                       out=root / f"twin-{key}", data_root=root, progress=False)
            for key in ("all-but-ordering", "mutex", "ordering")}
    return runs


def mutex_test_scores(run):
    """The segment scores of the mutex test videos, read with the mutex prompts."""
    module = load(run.best_checkpoint)
    data = load_training_data("synth", "mutex", BACKBONE, ENCODER, module_root(run), 0)
    return [module.score_video(LoadedVideo.of(item)) for item in data.tests["sim"]]


def module_root(run):
    return run.out_dir.parent


def test_which_task_key_has_a_one_task_twin(root, tmp_path):
    from timid.twins import training_twin

    assert training_twin("synth", "all-but-ordering", root) == "mutex"
    assert training_twin("synth", "all-but-mutex", root) == "ordering"
    assert training_twin("synth", "all", root) is None
    assert training_twin("synth", "mutex", root) is None
    make_feature_tree(tmp_path, dataset="three", tasks=("mutex", "ordering", "response"),
                      dim=16, text_dim=8)
    assert training_twin("three", "all-but-ordering", tmp_path) is None  # learns two tasks


def test_leaving_one_of_two_tasks_out_learns_what_the_other_task_alone_learns(twins):
    """The premise of taking a twin's weights: trained apart, the two runs score every video the
    same up to float rounding (one shared prompt pair against a pair gathered per video)."""
    held, alone, other = (mutex_test_scores(twins[k]) for k in ("all-but-ordering", "mutex", "ordering"))
    assert len(held) == len(alone) > 0
    assert all(np.allclose(a, b, rtol=1e-4, atol=1e-6) for a, b in zip(held, alone))
    assert not all(np.allclose(a, b, rtol=1e-4, atol=1e-6) for a, b in zip(held, other))


def test_a_run_with_its_twins_weights_tests_as_the_run_trained_for_real(root, twins):
    taken = train(Run("synth", "all-but-ordering", seed=3, **TINY, settings={"epochs": 2}),
                  out=root / "taken", data_root=root, trained_as=twins["mutex"].best_checkpoint,
                  progress=False)
    trained = twins["all-but-ordering"].metrics
    assert set(taken.metrics) == set(trained) == {"sim/ordering", "shifted/ordering"}
    for domain, metrics in trained.items():
        quality = {k: v for k, v in metrics.items() if k != "inference_seconds"}
        assert {k: taken.metrics[domain][k] for k in quality} == pytest.approx(quality, rel=1e-4,
                                                                               abs=1e-6)
    module = load(taken.best_checkpoint, task="ordering")
    ordering = np.load(paths.prompt_feature_path("synth", ENCODER, "ordering", root))
    np.testing.assert_array_equal(module.task_prompts[module.prompt_tasks.index("ordering")], ordering)
    assert not (root / "taken" / "logs").exists()  # nothing was trained


def test_the_weights_of_a_run_on_other_videos_are_refused(root, twins, tmp_path):
    with pytest.raises(TimidError, match="other statistics, so trained on other videos"):
        train(Run("synth", "all-but-ordering", seed=3, **TINY, settings={"epochs": 2}),
              out=tmp_path / "wrong", data_root=root, trained_as=twins["ordering"].best_checkpoint,
              progress=False)
    with pytest.raises(TimidError, match="another network"):
        train(Run("synth", "all-but-ordering", seed=3, **TINY, settings={"epochs": 2, "hidden_dim": 64}),
              out=tmp_path / "other", data_root=root, trained_as=twins["mutex"].best_checkpoint,
              progress=False)
    assert not (tmp_path / "wrong" / "metrics.json").exists()


def test_a_grid_trains_the_twin_once_and_tests_the_held_out_task_with_its_weights(root, tmp_path):
    from timid.experiments.grid import Cell, run_records

    cells = [Cell("synth", "timid", "full", key, 0) for key in ("all-but-ordering", "mutex")]
    options = {"backbone": BACKBONE, "prompt_encoder": ENCODER, "epochs": 1}
    held, alone = run_records(cells, tmp_path, "tiny", root, options, progress=False, jobs=2)
    # the twin's folder, relative to the cell's own (no machine path in the record)
    assert (cells[0].run_dir(tmp_path) / held["trained_as"]).resolve() == cells[1].run_dir(tmp_path).resolve()
    assert held["train_seconds"] == alone["train_seconds"]
    assert set(held["test"]) == {"sim/ordering", "shifted/ordering"}
    assert "trained_as" not in alone and (cells[1].run_dir(tmp_path) / "logs").is_dir()
    assert not (cells[0].run_dir(tmp_path) / "logs").exists()
    again = run_records(cells[:1], tmp_path, "tiny", root, options, progress=False)
    assert again == [held]
