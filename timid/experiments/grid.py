"""Run a grid of training cells and collect their test metrics as one tidy table.

A :class:`Cell` is one training run: a dataset, a model, its variant, a task and
a seed. :func:`run_grid` trains and tests each cell into
``<runs>/<dataset>/<task>/<model>/<variant>/seed<k>/`` and writes ``cell.json``
there when it is done (test metrics per domain and the wall time of training);
a cell whose ``cell.json`` exists is read back and not rerun, so an interrupted
grid resumes where it stopped. The table has one row per (cell, domain, metric):
columns ``dataset, model, variant, task, seed, domain, metric, value``; the
training time is the metric ``train_seconds`` of the domain ``train``.

Cells are independent, so ``jobs`` of them train at once, each in its own process
with an equal share of the cores (the profile's ``experiments.jobs``): on a 2-core
CPU two single-threaded trainings do about twice the work of one using both
cores. With ``$TIMID_SCHEDULER`` set, the cells go to that Dask cluster's workers
instead (:func:`cell_executor`). A cell's result depends on its seed and settings only, not on which
process trains it (the threads a process uses can change its last float bits,
so compare runs made with the same ``jobs``).
"""

from __future__ import annotations

import itertools
import json
import os
import time
from collections.abc import Iterable
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import pandas as pd

from timid import paths
from timid.errors import TimidError
from timid.executors import LocalExecutor, chosen
from timid.io import atomic_write_json, read_json

RECORD = "cell.json"
COLUMNS = ("dataset", "model", "variant", "task", "seed", "domain", "metric", "value")


@dataclass(frozen=True)
class Cell:
    """One training run of a grid."""

    dataset: str
    model: str
    variant: str
    task: str
    seed: int

    def run_dir(self, runs: str | os.PathLike) -> Path:
        return paths.run_dir(runs, self.dataset, self.task, self.model, self.variant, self.seed)

    def as_run(self, profile: str, options: dict[str, Any]):
        """The :class:`timid.engine.Run` it is, with the grid's ``options`` (features and
        settings: :meth:`~timid.engine.Run.from_options`)."""
        from timid.engine import Run

        return Run.from_options(self.dataset, self.task, options, model=self.model,
                                variant=self.variant, seed=self.seed, profile=profile)


def grid(datasets: Iterable[str], models: Iterable[tuple[str, str]], tasks: Iterable[str],
         seeds: Iterable[int]) -> list[Cell]:
    """Every combination; ``models`` are ``(model, variant)`` pairs."""
    return [Cell(d, m, v, t, int(s)) for d, (m, v), t, s
            in itertools.product(datasets, models, tasks, seeds)]


def train_cell(cell: Cell, run_dir: Path, profile: str, data_root, options: dict[str, Any],
               trained_as: str | None = None):
    """Train and test one cell (``trained_as``: with the weights of that checkpoint, no
    training), or read back a run trained there before; its :class:`timid.engine.TrainResult`."""
    from timid.engine import train

    return train(cell.as_run(profile, options), out=run_dir, data_root=data_root,
                 existing="resume", progress=False, trained_as=trained_as)


def twin_cell(cell: Cell, data_root: str | os.PathLike | None = None) -> Cell | None:
    """The one-task cell that trains as ``cell`` does (:func:`timid.twins.training_twin`),
    or ``None``: such a cell takes its twin's weights instead of training them again."""
    from timid.twins import training_twin

    task = training_twin(cell.dataset, cell.task, data_root)
    return None if task is None else replace(cell, task=task)


@dataclass
class LoadedCell:
    """A finished cell's trained module, its test items and their scores, per domain."""

    module: Any
    items: dict[str, list]
    scores: dict[str, list]

    def find(self, domain: str, key: str) -> tuple[Any, Any]:
        """The item and the scores of one test video."""
        for item, scored in zip(self.items[domain], self.scores[domain]):
            if item.key == key:
                return item, scored
        raise KeyError(f"no test video {key!r} in domain {domain!r}")


def load_cell(record: dict, data_root: str | os.PathLike | None = None) -> LoadedCell:
    """Load a finished cell's checkpoint and score its test videos again."""
    from timid.engine import domain_test_sets, evaluate_tests, load

    module = load(record["checkpoint"])
    tests = domain_test_sets(module, record["cell"]["dataset"], data_root=data_root)
    return LoadedCell(module, tests, evaluate_tests(module, tests)[1])


def trained_with(cell: Cell, profile: str, options: dict[str, Any]) -> dict[str, Any]:
    """What a cell's training depends on beyond its name: the model's settings in ``profile``
    and the feature config, each after ``options`` (in JSON types, as a record holds them)."""
    from timid.engine import FEATURE_OPTIONS, model_settings
    from timid.models import get_model
    from timid.profiles import get_profile

    run = cell.as_run(profile, options)
    settings = model_settings(get_model(cell.model), profile, run.settings)
    features = replace(get_profile(profile).features,
                       **{k: getattr(run, k) for k in FEATURE_OPTIONS if getattr(run, k)})
    return json.loads(json.dumps({"settings": asdict(settings), "features": asdict(features)}))


def differences(record: dict[str, Any], setup: dict[str, Any]) -> list[str]:
    """``name: recorded ..., now ...`` for every entry of ``setup`` (and field of a section of
    it) that ``record`` holds otherwise or not at all."""
    found = []
    for key, wanted in setup.items():
        held = record.get(key)
        if isinstance(wanted, dict) and isinstance(held, dict) and key != "cell":
            found += [f"{key}.{name}: recorded {held.get(name)!r}, now {wanted.get(name)!r}"
                      for name in sorted(set(wanted) | set(held)) if held.get(name) != wanted.get(name)]
        elif held != wanted:
            found.append(f"{key}: recorded {held!r}, now {wanted!r}")
    return found


def run_cell(cell: Cell, runs: str | os.PathLike, profile: str,
             data_root: str | os.PathLike | None = None,
             options: dict[str, Any] | None = None) -> dict:
    """The record of one cell: read back when finished, else trained, tested and saved.

    ``options`` go to training as they are (``backbone``, ``epochs``, ...); they and the
    settings the cell trains with (:func:`trained_with`: a profile's later change too) are
    part of what a finished record must match. A cell with a :func:`twin_cell` is tested
    with the weights of its twin (run first when it is not finished); its record names the
    twin (``trained_as``) and gives the twin's training time.
    """
    options = dict(options or {})
    run_dir = cell.run_dir(runs)
    record_file = run_dir / RECORD
    setup = {"cell": asdict(cell), "profile": profile, "options": options,
             **trained_with(cell, profile, options)}
    if record_file.exists():
        record = read_json(record_file)
        differ = differences(record, setup)
        if differ:
            raise TimidError(f"{record_file}: made with other settings ({'; '.join(differ[:3])}"
                             f"{'; ...' if len(differ) > 3 else ''}); remove the folder to rerun it")
        return record | {"checkpoint": str(run_dir / record["checkpoint"])}
    twin = twin_cell(cell, data_root)
    if twin is not None:
        trained = run_cell(twin, runs, profile, data_root, options)
        result = train_cell(cell, run_dir, profile, data_root, options, trained["checkpoint"])
        record = setup | {"test": result.metrics, "checkpoint": str(result.best_checkpoint),
                          "train_seconds": trained["train_seconds"],
                          "trained_as": os.path.relpath(twin.run_dir(runs), run_dir)}
    else:
        start = time.perf_counter()
        result = train_cell(cell, run_dir, profile, data_root, options)
        seconds = result.train_seconds  # None: a run of older code, its time not recorded
        record = setup | {"test": result.metrics, "checkpoint": str(result.best_checkpoint),
                          "train_seconds": round(time.perf_counter() - start, 2)
                          if seconds is None else seconds}
    stored = record | {"checkpoint": os.path.relpath(record["checkpoint"], run_dir)}
    atomic_write_json(record_file, stored)  # the checkpoint relative to the cell's folder
    return record


def records_table(records: Iterable[dict]) -> pd.DataFrame:
    """The tidy table of cell records."""
    rows = []
    for record in records:
        cell = record["cell"]
        base = [cell[k] for k in ("dataset", "model", "variant", "task", "seed")]
        for domain, metrics in sorted(record["test"].items()):
            rows += [(*base, domain, name, float(metrics[name])) for name in sorted(metrics)]
        rows.append((*base, "train", "train_seconds", float(record["train_seconds"])))
    return pd.DataFrame(rows, columns=list(COLUMNS))


def _share_cores(threads: int) -> None:
    import torch

    torch.set_num_threads(threads)


def cell_executor(jobs: int):
    """Where a grid's cells train (a context manager): the workers of the Dask scheduler named
    by ``$TIMID_SCHEDULER`` when it is set (:func:`timid.executors.chosen`), else ``jobs``
    processes of this machine, each with an equal share of its cores (one: this process)."""
    if jobs < 1:
        raise TimidError(f"jobs must be at least 1, not {jobs}")
    threads = max(1, (os.cpu_count() or 1) // jobs)
    return chosen(None, lambda: LocalExecutor(jobs, initializer=_share_cores, initargs=(threads,)))


def run_records(cells: Iterable[Cell], runs: str | os.PathLike, profile: str,
                data_root: str | os.PathLike | None = None,
                options: dict[str, Any] | None = None, progress: bool = True,
                jobs: int | None = None) -> list[dict]:
    """Run (or read back) every distinct cell; their records in order of first appearance.

    ``jobs`` cells train at once in their own processes (default: the profile's
    ``experiments.jobs``), or on a Dask cluster (:func:`cell_executor`); finished cells are
    read back here, and so are the cells that take a twin's weights (:func:`twin_cell`), once
    every cell that trains is done. The first failure stops the other cells and is raised.
    """
    from tqdm.auto import tqdm

    from timid.profiles import get_profile

    distinct = list(dict.fromkeys(cells))
    jobs = int(jobs or get_profile(profile).experiments.jobs)
    todo = [cell for cell in distinct if not (cell.run_dir(runs) / RECORD).exists()
            and twin_cell(cell, data_root) is None]
    with tqdm(total=len(distinct), desc="cells", unit="run", disable=not progress) as bar, \
            cell_executor(jobs) as executor:
        records = {cell: run_cell(cell, runs, profile, data_root, options)  # read back, checked
                   for cell in distinct if (cell.run_dir(runs) / RECORD).exists()}
        bar.update(len(records))
        calls = [(cell, runs, profile, data_root, options) for cell in todo]
        for index, record in executor.run(run_cell, calls):
            records[todo[index]] = record
            bar.update()
        for cell in distinct:  # the twins' weights: their twins are trained now
            if cell not in records:
                records[cell] = run_cell(cell, runs, profile, data_root, options)
                bar.update()
    return [records[cell] for cell in distinct]


def run_grid(cells: Iterable[Cell], runs: str | os.PathLike, profile: str,
             data_root: str | os.PathLike | None = None, options: dict[str, Any] | None = None,
             progress: bool = True, jobs: int | None = None) -> pd.DataFrame:
    """Run (or read back) every cell; the tidy table of all their metrics."""
    return records_table(run_records(cells, runs, profile, data_root, options, progress, jobs))
