"""Executors (timid.executors): this machine's pool and a real two-worker Dask cluster started
here give the same dataset and features to the byte; a job whose worker dies is done again; an
address nothing answers on is a one-line error before anything is written."""

from __future__ import annotations

import logging
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

import cloudpickle
import numpy as np
import pytest

from timid import paths
from timid.cli import main
from timid.errors import TimidError
from timid.executors import SCHEDULER_VARIABLE, DaskExecutor, LocalExecutor, chosen, executor_for
from timid.features.cache import extract_dataset
from timid.profiles import get_profile
from timid.sim import generate as gen

# a small dataset: the tiny profile's mutex executions at 48 px and 5 fps, its shifted domain included
SMALL = replace(get_profile("tiny"), dataset=replace(get_profile("tiny").dataset, tasks=("mutex",),
                                                     image_size=48, fps=5))
FEATURES = SMALL.features
UNREACHABLE = "tcp://127.0.0.1:9"  # the discard port: nothing listens there

cloudpickle.register_pickle_by_value(sys.modules[__name__])  # the workers get this module's jobs


@pytest.fixture(scope="module")
def cluster():
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                      silence_logs=logging.ERROR) as local:
        yield local.scheduler_address


@pytest.fixture(scope="module")
def pooled(tmp_path_factory):
    """The small dataset made by this machine's pool of two processes, and its features."""
    root = tmp_path_factory.mktemp("pool")
    manifest = gen.generate_dataset(SMALL, root=root, seed=3, workers=2, progress=False)
    extract_dataset(manifest.name, FEATURES, root=root, progress=False, threads=1)
    return root, manifest


def feature_bytes(root: Path, name: str) -> dict[str, bytes]:
    folder = paths.features_dir(name, FEATURES.backbone, root)
    return {file.relative_to(folder).as_posix(): file.read_bytes() for file in sorted(folder.rglob("*"))
            if file.is_file()}


def test_the_local_pool_reports_each_job_as_it_finishes_not_in_order():
    arrived = {index: time.perf_counter()
               for index, _ in LocalExecutor(2).run(time.sleep, [(6,), (0,)])}
    assert list(arrived) == [1, 0]
    assert arrived[0] - arrived[1] > 3, "the quick job's result waited for the slow one"


def test_a_failing_job_is_raised_by_either_executor(cluster):
    for executor in (LocalExecutor(1), LocalExecutor(2), DaskExecutor(cluster)):
        with executor, pytest.raises(ValueError, match="'x'"):
            dict(executor.run(int, [("1",), ("x",), ("3",)]))
    with DaskExecutor(cluster) as executor:
        assert dict(executor.run(int, [("1",), ("2",)])) == {0: 1, 1: 2}
        assert executor.slots == 2


def test_the_dataset_and_its_features_made_on_a_dask_cluster_are_the_pools_to_the_byte(
        cluster, pooled, tmp_path):
    root, expected = pooled
    with DaskExecutor(cluster) as executor:
        manifest = gen.generate_dataset(SMALL, root=tmp_path, seed=3, progress=False, executor=executor)
        assert manifest.files == expected.files
        summary = extract_dataset(manifest.name, FEATURES, root=tmp_path, progress=False,
                                  executor=executor)
    assert not summary["failed"] and len(summary["extracted"]) == summary["videos"]
    assert feature_bytes(tmp_path, manifest.name) == feature_bytes(root, expected.name)


def dies_once(job, config, name, root, key):
    """The episode job, but the first worker that takes episode ``DOOMED`` dies on it."""
    marker = Path(root) / "died-once"
    if job.id == DOOMED and not marker.exists():
        marker.touch()
        os._exit(1)  # the worker process is lost mid-job: no exception, no result
    return gen.run_episode(job, config, name, root, key)


DOOMED = gen.plan_jobs(SMALL.dataset, 3)[1].id


def test_a_job_whose_worker_is_lost_is_done_again_on_another(cluster, pooled, tmp_path, monkeypatch):
    _, expected = pooled
    monkeypatch.setattr(gen, "run_episode", dies_once)
    with DaskExecutor(cluster) as executor:
        manifest = gen.generate_dataset(SMALL, root=tmp_path, seed=3, progress=False, executor=executor)
    assert (tmp_path / "died-once").exists(), "no worker was lost"
    assert manifest.files == expected.files


def test_the_grid_and_generation_take_the_scheduler_from_the_environment(cluster, monkeypatch):
    monkeypatch.setenv(SCHEDULER_VARIABLE, cluster)
    with chosen(None, lambda: LocalExecutor(2)) as executor:
        assert isinstance(executor, DaskExecutor)
    given = LocalExecutor(1)
    with chosen(given) as executor:
        assert executor is given
    monkeypatch.delenv(SCHEDULER_VARIABLE)
    with chosen(None) as executor:
        assert executor is None


def test_an_unreachable_scheduler_is_a_one_line_error_before_anything_is_written(tmp_path, capsys):
    root = tmp_path / "data"
    for command in (["generate", "--profile", "tiny"], ["extract", "--profile", "tiny"]):
        code = main([*command, "--data-root", str(root), "--executor", "dask", "--address", UNREACHABLE])
        assert code != 0
        lines = capsys.readouterr().err.strip().splitlines()
        assert len(lines) == 1
        if command[0] == "generate":
            assert f"dask scheduler {UNREACHABLE}: cannot connect" in lines[0]
    assert not root.exists() or not any(root.rglob("*"))


def test_executor_arguments_are_checked():
    with pytest.raises(TimidError, match="needs --address"):
        executor_for("dask")
    with pytest.raises(TimidError, match="the local executor has none"):
        executor_for("local", UNREACHABLE)
    with pytest.raises(TimidError, match="unknown executor"):
        executor_for("ray", UNREACHABLE)
    with pytest.raises(TimidError, match="at least 1"):
        LocalExecutor(0)
    assert np.array_equal(sorted(dict(LocalExecutor(1).run(abs, [(-1,), (2,)])).values()), [1, 2])
