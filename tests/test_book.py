"""The notebook runner: plan, failures named by notebook and cell, resume, site build."""

import json

import nbformat
import pytest

from timid import book
from timid.errors import TimidError


def write_notebook(path, *sources):
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_code_cell("profile = 'tiny'\ndata_root = ''\noutput_dir = ''\nseed = 0",
                                          metadata={"tags": ["parameters"]})]
    nb.cells += [nbformat.v4.new_code_cell(s) for s in sources]
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    nbformat.write(nb, path)


@pytest.fixture
def scratch_notebooks(tmp_path, monkeypatch):
    folder = tmp_path / "notebooks"
    folder.mkdir()
    monkeypatch.setattr(book, "NOTEBOOK_DIR", folder)
    return folder


def test_plan_follows_the_data_flow_and_runs_training_once_per_task():
    names = [run.name for run in book.plan()]
    assert names[:4] == ["01_dataset", "02_features", "03_train_mutex", "03_train_ordering"]
    assert names[4:11] == ["04_sim2real", "05_ablations", "06_baselines", "07_qualitative",
                           "08_multitask", "09_signal", "results"]
    # the walkthrough and the intro show a trained model, so they run after the chapters
    assert names[11:] == ["00_walkthrough", "intro"]


def test_only_selects_by_stem_or_run_name():
    assert [r.name for r in book.plan(["03_train"])] == ["03_train_mutex", "03_train_ordering"]
    assert [r.name for r in book.plan(["03_train_ordering"])] == ["03_train_ordering"]


def test_missing_notebook_is_named(scratch_notebooks):
    with pytest.raises(TimidError, match=r"notebook .*00_walkthrough\.ipynb not found"):
        book.plan(["00_walkthrough"])


def test_failing_notebook_names_notebook_and_cell_and_keeps_its_copy(scratch_notebooks, tmp_path):
    write_notebook(scratch_notebooks / "00_walkthrough.ipynb", "x = 1", "raise RuntimeError('boom')")
    run = book.plan(["00_walkthrough"])[0]
    with pytest.raises(book.NotebookFailedError, match=r"00_walkthrough.ipynb.*cell 3 \[raise.*RuntimeError: boom"):
        book.execute(run, tmp_path / "out", {"profile": "tiny", "seed": 0})
    executed = tmp_path / "out" / "book" / "notebooks"
    assert not (executed / "00_walkthrough.ipynb").exists()
    assert (executed / "00_walkthrough.failed.ipynb").exists()


def test_parameters_are_injected_and_a_current_copy_is_skipped(scratch_notebooks, tmp_path):
    write_notebook(scratch_notebooks / "00_walkthrough.ipynb", "print(f'profile={profile} seed={seed}')")
    run = book.plan(["00_walkthrough"])[0]
    params = {"profile": "default", "seed": 7}
    assert book.execute(run, tmp_path, params) == "ran"
    executed = tmp_path / "book" / "notebooks" / "00_walkthrough.ipynb"
    outputs = json.loads(executed.read_text())["cells"][-1]["outputs"]
    assert "".join(outputs[0]["text"]) == "profile=default seed=7\n"
    assert book.execute(run, tmp_path, params) == "skipped"
    assert book.execute(run, tmp_path, {**params, "seed": 8}) == "ran"


def test_progress_bars_are_dropped_from_the_executed_copy_and_the_rest_is_kept(scratch_notebooks, tmp_path):
    write_notebook(scratch_notebooks / "00_walkthrough.ipynb",
                   "from tqdm.auto import tqdm\nfor _ in tqdm(range(3), desc='steps'):\n    pass\nprint('done')")
    book.execute(book.plan(["00_walkthrough"])[0], tmp_path, {"profile": "tiny"})
    outputs = json.loads((tmp_path / "book" / "notebooks" / "00_walkthrough.ipynb").read_text())[
        "cells"][-1]["outputs"]
    assert not [o for o in outputs if book.WIDGET_VIEW in o.get("data", {})]
    assert "done\n" in ["".join(o.get("text", "")) for o in outputs if o.get("name") == "stdout"]


def test_the_executed_copy_leaves_out_its_parameter_cells_and_folds_untagged_code(scratch_notebooks, tmp_path):
    write_notebook(scratch_notebooks / "00_walkthrough.ipynb", "x = 1", "y = 2")
    notebook = nbformat.read(scratch_notebooks / "00_walkthrough.ipynb", as_version=4)
    notebook.cells[-1].metadata["tags"] = ["remove-input"]  # a page's own choice is kept
    nbformat.write(notebook, scratch_notebooks / "00_walkthrough.ipynb")
    book.execute(book.plan(["00_walkthrough"])[0], tmp_path, {"profile": "tiny", "seed": 3})
    cells = json.loads((tmp_path / "book" / "notebooks" / "00_walkthrough.ipynb").read_text())["cells"]
    tags = {"".join(c["source"]).splitlines()[0]: c["metadata"]["tags"] for c in cells}
    assert tags["profile = 'tiny'"] == ["parameters", "remove-cell"]
    assert tags["# Parameters"] == ["injected-parameters", "remove-cell"]
    assert tags["x = 1"] == ["hide-input"] and tags["y = 2"] == ["remove-input"]


def test_a_page_run_once_per_task_names_its_task_in_its_title():
    notebook = {"cells": [{"cell_type": "code", "source": "# not a title"},
                          {"cell_type": "markdown", "source": ["# 03 · Training\n", "text"]},
                          {"cell_type": "markdown", "source": "# another"}]}
    book.name_task_in_title(notebook, "ordering")
    assert notebook["cells"][1]["source"] == "# 03 · Training: ordering\ntext"
    assert notebook["cells"][2]["source"] == "# another" and notebook["cells"][0]["source"] == "# not a title"


def test_the_timings_page_lists_each_executed_notebook_in_run_order(scratch_notebooks, tmp_path):
    write_notebook(scratch_notebooks / "00_walkthrough.ipynb", "x = 1")
    write_notebook(scratch_notebooks / "01_dataset.ipynb", "y = 2")
    for stem in ("01_dataset", "00_walkthrough"):
        book.execute(book.plan([stem])[0], tmp_path, {"profile": "tiny", "seed": 0})
    copy = tmp_path / "book" / "notebooks" / "01_dataset.ipynb"
    notebook = json.loads(copy.read_text())
    notebook["metadata"]["timid"]["seconds"] = 75.5
    copy.write_text(json.dumps(notebook))
    page = book.write_timings(tmp_path).read_text()
    rows = [line for line in page.splitlines() if line.startswith("| 0")]
    assert [row.split(" | ")[0] for row in rows] == ["| 01_dataset", "| 00_walkthrough"]
    assert rows[0] == "| 01_dataset | tiny | 1 min 15.5 s |"
    assert "| **all notebooks** | | **1 min" in page
