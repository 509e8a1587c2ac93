"""tests/mutation_report.py: the score and survivors it reads from mutmut's ``.meta`` files."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

_SPEC = importlib.util.spec_from_file_location("mutation_report", Path(__file__).with_name("mutation_report.py"))
mutation_report = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(mutation_report)


def _write_meta(root: Path, module: str, codes: dict[str, int | None]) -> None:
    meta = root / f"{module}.meta"
    meta.parent.mkdir(parents=True, exist_ok=True)
    meta.write_text(json.dumps({"exit_code_by_key": codes, "durations_by_key": {}}))


def test_status_table_agrees_with_the_installed_mutmut():
    stats = pytest.importorskip("mutmut.stats")
    theirs = dict(stats.status_by_exit_code)
    ours = {code: s for code, s in mutation_report.STATUS.items()}
    ours[2] = "check was interrupted by user"  # our shorter name for the same verdict
    assert ours == theirs
    assert stats.status_by_exit_code[999] == "suspicious" == mutation_report.status(999)


def test_report_scores_each_module_and_lists_its_survivors(tmp_path, capsys):
    # a.py: 3 killed (1, 3, a timeout), 1 survivor, 1 interrupted (not checked): 3 of 4 = 75 %
    _write_meta(tmp_path, "pkg/a.py", {"pkg.a.x_f__mutmut_1": 1, "pkg.a.x_f__mutmut_2": 3,
                                       "pkg.a.x_f__mutmut_3": 36, "pkg.a.x_f__mutmut_4": 0,
                                       "pkg.a.x_f__mutmut_5": 2})
    # b.py: 2 killed and a mutant no test reaches: 2 of 3
    _write_meta(tmp_path, "pkg/b.py", {"pkg.b.x_g__mutmut_1": 1, "pkg.b.x_g__mutmut_2": 1,
                                       "pkg.b.x_g__mutmut_3": 33})
    assert mutation_report.main(["--mutants", str(tmp_path), "--min", "60"]) == 1  # a.py incomplete
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "pkg/a.py: 75.0 % killed (3 of 4 checked; 1 interrupted, 1 survived, 1 timeout)"
    assert out[1:3] == ["    timeout: pkg.a.x_f__mutmut_3", "    survived: pkg.a.x_f__mutmut_4"]
    assert out[3] == "pkg/b.py: 66.7 % killed (2 of 3 checked; 1 no tests)"
    assert out[4] == "    no tests: pkg.b.x_g__mutmut_3"
    assert out[5] == "all: 71.4 % killed (5 of 7 checked)"


def test_report_passes_only_complete_modules_at_the_minimum(tmp_path):
    _write_meta(tmp_path, "m.py", {"m.x_f__mutmut_1": 1, "m.x_f__mutmut_2": 1, "m.x_f__mutmut_3": 0})
    assert mutation_report.main(["--mutants", str(tmp_path), "--min", "66"]) == 0
    assert mutation_report.main(["--mutants", str(tmp_path), "--min", "67"]) == 1
    _write_meta(tmp_path, "m.py", {"m.x_f__mutmut_1": 1, "m.x_f__mutmut_2": None})
    assert mutation_report.main(["--mutants", str(tmp_path), "--min", "50"]) == 1


def test_report_without_results_says_so(tmp_path, capsys):
    assert mutation_report.main(["--mutants", str(tmp_path / "none")]) == 2
    assert "run `mutmut run` first" in capsys.readouterr().err
