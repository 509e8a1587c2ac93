"""Run the notebooks with papermill and build the site with Jupyter Book.

``timid reproduce`` executes :data:`NOTEBOOKS` in order, injecting the profile,
data root, output folder and seed into each notebook's ``parameters`` cell, and
writes the executed copies to ``<out>/book/notebooks/`` where ``_toc.yml``
points. A notebook whose executed copy was made from the same source and
parameters is skipped (``force`` reruns it), so a stopped run resumes. Then
Jupyter Book 1.x builds ``<out>/_build/html`` with execution off.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from timid import paths
from timid.errors import TimidError
from timid.io import atomic_write_text
from timid.paths import REPO_ROOT
from timid.profiles import get_profile

NOTEBOOK_DIR = REPO_ROOT / "notebooks"
EXECUTED_DIR = Path("book") / "notebooks"
BOOK_SOURCES = ("_config.yml", "_toc.yml", "book")
KERNEL = "python3"

#: Notebook stems in execution order (not the site's order, see ``_toc.yml``), each with the
#: parameter sets it runs with.
NOTEBOOKS: tuple[tuple[str, tuple[dict[str, Any], ...]], ...] = (
    ("01_dataset", ({},)),
    ("02_features", ({},)),
    ("03_train", ({"task": "mutex"}, {"task": "ordering"})),
    ("04_sim2real", ({},)),
    ("05_ablations", ({},)),
    ("06_baselines", ({},)),
    ("07_qualitative", ({},)),
    ("08_multitask", ({},)),
    ("09_signal", ({},)),
    ("results", ({},)),
    # The site's first pages run last: they show an execution scored by TIMID.
    ("00_walkthrough", ({},)),
    ("intro", ({},)),
)


class NotebookFailedError(TimidError):
    """A notebook raised during execution; the message names it and the cell."""

    exit_code = 1


@dataclass(frozen=True)
class NotebookRun:
    """One execution of a source notebook with its own parameters."""

    stem: str
    params: dict[str, Any] = field(default_factory=dict)

    @property
    def name(self) -> str:
        return "_".join([self.stem, *(str(v) for v in self.params.values())])

    @property
    def source(self) -> Path:
        return NOTEBOOK_DIR / f"{self.stem}.ipynb"


def every_run() -> list[NotebookRun]:
    """Every notebook run of the book, in the order they execute."""
    return [NotebookRun(stem, params) for stem, variants in NOTEBOOKS for params in variants]


def plan(only: list[str] | None = None) -> list[NotebookRun]:
    """The runs to execute, in order; ``only`` keeps runs by stem or by run name."""
    runs = every_run()
    if only:
        known = {r.stem for r in runs} | {r.name for r in runs}
        unknown = [name for name in only if name not in known]
        if unknown:
            raise TimidError(f"unknown notebook {unknown[0]!r} (choose from: {', '.join(sorted(known))})")
        runs = [r for r in runs if r.stem in only or r.name in only]
    for run in runs:
        if not run.source.exists():
            raise TimidError(f"notebook {run.source} not found")
    return runs


def _fingerprint(run: NotebookRun, parameters: dict[str, Any]) -> str:
    """Source, parameters and the profile's definition: a change to any of them reruns."""
    digest = hashlib.sha256(run.source.read_bytes())
    digest.update(json.dumps(parameters, sort_keys=True).encode())
    digest.update(json.dumps(get_profile(parameters["profile"]).to_dict(), sort_keys=True).encode())
    return digest.hexdigest()


def _is_current(path: Path, fingerprint: str) -> bool:
    if not path.exists():
        return False
    try:
        metadata = json.loads(path.read_text(encoding="utf-8")).get("metadata", {})
    except (OSError, json.JSONDecodeError):
        return False
    return metadata.get("timid", {}).get("fingerprint") == fingerprint


WIDGET_VIEW = "application/vnd.jupyter.widget-view+json"  # a live widget: a progress bar here


def name_task_in_title(notebook: dict, task: str) -> None:
    """Append ``: <task>`` to the notebook's first heading (its page title)."""
    for cell in notebook["cells"]:
        if cell["cell_type"] != "markdown":
            continue
        lines = "".join(cell["source"]).split("\n")
        if lines[0].startswith("# "):
            cell["source"] = "\n".join([f"{lines[0]}: {task}", *lines[1:]])
            return


def _stamp(path: Path, fingerprint: str, parameters: dict[str, Any], seconds: float) -> None:
    """Record what made the copy (the parameters in its metadata); leave the parameter cells
    (the defaults and papermill's, with this machine's paths) out of the site, fold every
    other code cell's input behind a toggle (a page reads prose, figure, prose) unless it is
    tagged already, and drop the progress bars' widget outputs, which a saved notebook can
    only show frozen at their first state (``0/164``)."""
    notebook = json.loads(path.read_text(encoding="utf-8"))
    if "task" in parameters:  # a page run once per task names its task in its title
        name_task_in_title(notebook, parameters["task"])
    for cell in notebook["cells"]:
        tags = cell.setdefault("metadata", {}).setdefault("tags", [])
        if {"parameters", "injected-parameters"} & set(tags):
            if "remove-cell" not in tags:
                tags.append("remove-cell")
        elif cell["cell_type"] == "code" and not any(t.startswith(("remove-", "hide-")) for t in tags):
            tags.append("hide-input")
        if "outputs" in cell:
            cell["outputs"] = [o for o in cell["outputs"] if WIDGET_VIEW not in o.get("data", {})]
    notebook.setdefault("metadata", {})["timid"] = {
        "fingerprint": fingerprint, "parameters": parameters, "seconds": round(seconds, 1),
    }
    path.write_text(json.dumps(notebook, indent=1), encoding="utf-8")


def _source_cell(source: Path, cell_source: str) -> int | str:
    """1-based number of the source notebook's cell with this code (papermill counts its own)."""
    cells = json.loads(source.read_text(encoding="utf-8"))["cells"]
    for number, cell in enumerate(cells, start=1):
        if "".join(cell["source"]).strip() == cell_source.strip():
            return number
    return "?"


def execute(run: NotebookRun, out: Path, parameters: dict[str, Any], force: bool = False) -> str:
    """Execute one run into ``out/book/notebooks/<name>.ipynb``; returns "ran" or "skipped"."""
    import papermill
    from papermill.exceptions import PapermillExecutionError

    params = {**parameters, **run.params}
    target = out / EXECUTED_DIR / f"{run.name}.ipynb"
    fingerprint = _fingerprint(run, params)
    if not force and _is_current(target, fingerprint):
        return "skipped"
    target.parent.mkdir(parents=True, exist_ok=True)
    running = target.with_name(f".{run.name}.running.ipynb")
    failed = target.with_name(f"{run.name}.failed.ipynb")
    failed.unlink(missing_ok=True)
    start = time.perf_counter()
    try:
        papermill.execute_notebook(
            str(run.source), str(running), parameters=params, kernel_name=KERNEL,
            progress_bar=False, cwd=str(out),
        )
    except PapermillExecutionError as err:
        os.replace(running, failed)
        first_line = err.source.strip().splitlines()[0] if err.source.strip() else ""
        raise NotebookFailedError(
            f"notebook {run.source.name} ({run.name}) failed in cell {_source_cell(run.source, err.source)}"
            f" [{first_line[:60]}]: {err.ename}: {err.evalue}; executed copy: {failed}"
        ) from None
    except Exception as err:  # kernel died, missing parameters cell, ...
        running.unlink(missing_ok=True)
        raise NotebookFailedError(f"notebook {run.source.name} ({run.name}) could not run: {err}") from None
    _stamp(running, fingerprint, params, time.perf_counter() - start)
    os.replace(running, target)
    return "ran"


def stage_book_sources(out: Path) -> None:
    """Copy the book's configuration and pages into ``out`` unless it is the repository."""
    if out.resolve() == REPO_ROOT.resolve():
        return
    for name in BOOK_SOURCES:
        source, dest = REPO_ROOT / name, out / name
        if source.is_dir():
            shutil.copytree(source, dest, dirs_exist_ok=True,
                            ignore=shutil.ignore_patterns("notebooks", "_build"))
        else:
            shutil.copy2(source, dest)


TIMINGS_PAGE = "timings.md"  # written beside the executed notebooks, listed in _toc.yml


def executed_stamps(out: Path) -> list[tuple[NotebookRun, dict[str, Any]]]:
    """Each executed notebook of the run in ``out`` with what :func:`_stamp` recorded in its
    copy's metadata (its wall ``seconds``, its ``parameters``), in the order they run; a
    notebook not executed is left out."""
    folder = out / EXECUTED_DIR
    stamps = []
    for run in every_run():
        copy = folder / f"{run.name}.ipynb"
        if copy.exists():
            notebook = json.loads(copy.read_text(encoding="utf-8"))
            stamps.append((run, notebook.get("metadata", {}).get("timid", {})))
    return stamps


def write_timings(out: Path) -> Path:
    """The site's page of pipeline times: each executed notebook's wall time and profile
    (:func:`executed_stamps`); a notebook skipped as current keeps the time of the run that
    executed it."""
    folder = out / EXECUTED_DIR
    rows, total = [], 0.0
    for run, stamp in executed_stamps(out):
        seconds = float(stamp.get("seconds", 0.0))
        total += seconds
        rows.append(f"| {run.name} | {stamp.get('parameters', {}).get('profile', '?')} | "
                    f"{_minutes(seconds)} |")
    lines = ["# Pipeline times", "",
             "What each notebook of the run that built this site took, wall time on its machine "
             "(a notebook that was current and skipped keeps the time of the run that executed "
             "it; `timid generate` and `timid extract` run inside notebooks 01 and 02).", "",
             "| notebook | profile | wall time |", "| --- | --- | --- |", *rows,
             f"| **all notebooks** | | **{_minutes(total)}** |", ""]
    path = folder / TIMINGS_PAGE
    folder.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, "\n".join(lines))
    return path


def _minutes(seconds: float) -> str:
    return f"{int(seconds // 60)} min {seconds % 60:04.1f} s"


def build_site(out: Path) -> Path:
    """Build the site of ``out`` with Jupyter Book (execution off), its pipeline times page
    first (:func:`write_timings`); returns ``_build/html``."""
    stage_book_sources(out)
    write_timings(out)
    jupyter_book = Path(sys.executable).with_name("jupyter-book")
    command = [str(jupyter_book), "build", str(out), "--quiet"]
    result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        tail = "\n".join((result.stdout + result.stderr).strip().splitlines()[-15:])
        raise TimidError(f"jupyter-book build of {out} failed:\n{tail}")
    return out / "_build" / "html"


def reproduce(profile: str, out: Path | None = None, data_root: Path | None = None,
              seed: int = 0, only: list[str] | None = None, force: bool = False,
              book: bool = True, report: Callable[[str], None] = print) -> Path | None:
    """Run the notebooks of ``profile`` in order, then build the site; returns its folder."""
    from tqdm.auto import tqdm

    get_profile(profile)  # unknown profile: fail before anything runs
    out = Path(out or REPO_ROOT).resolve()
    data_root = paths.data_root(data_root).resolve()
    runs = plan(only)
    parameters = {"profile": profile, "data_root": str(data_root),
                  "output_dir": str(out / "outputs" / profile), "seed": seed}
    bar = tqdm(runs, desc="notebooks", unit="nb", file=sys.stderr)
    for run in bar:
        bar.set_postfix_str(run.name)
        start = time.perf_counter()
        status = execute(run, out, parameters, force=force)
        report(f"{run.name}: {status} ({time.perf_counter() - start:.1f} s)")
    if not book:
        return None
    start = time.perf_counter()
    html = build_site(out)
    report(f"site: {html / 'index.html'} ({time.perf_counter() - start:.1f} s)")
    return html
