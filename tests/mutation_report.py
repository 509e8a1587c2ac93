"""Summarise the last `mutmut run`: the score of each mutated module and its surviving mutants.

Run by `make mutation` after `mutmut run`; reads mutmut's per-file results (``mutants/**/*.py.meta``).
A module's score is killed / checked, where a timeout and a mutant caught by the type checker
count as killed (as in ``mutmut badge``) and a mutant not run yet (or whose run was interrupted)
is not checked. Exit code 1 when a module's score is below ``--min`` (default 85 %) or some
mutant is not checked yet, 2 when there are no results.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from pathlib import Path

# mutmut 3.8.1's verdict of each exit code of a mutant's test run (mutmut.stats.status_by_exit_code;
# any other code is "suspicious"); tests/test_mutation_report.py compares the two tables.
STATUS = {
    None: "not checked",
    0: "survived",
    1: "killed",
    3: "killed",  # an internal error of pytest
    2: "interrupted",  # mutmut: "check was interrupted by user"
    5: "no tests",
    33: "no tests",
    34: "skipped",
    35: "suspicious",
    36: "timeout",
    24: "timeout",  # SIGXCPU
    -24: "timeout",
    152: "timeout",
    255: "timeout",
    37: "caught by type check",
    -11: "segfault",
    -9: "segfault",
}
KILLED = ("killed", "timeout", "caught by type check")
UNCHECKED = ("not checked", "interrupted")


def status(code: int | None) -> str:
    return STATUS.get(code, "suspicious")


def module_results(mutants: Path) -> dict[str, dict[str, str]]:
    """``{module path: {mutant name: status}}``, from every ``.meta`` file under ``mutants``."""
    results = {}
    for meta in sorted(mutants.rglob("*.py.meta")):
        codes = json.loads(meta.read_text())["exit_code_by_key"]
        module = str(meta.relative_to(mutants)).removesuffix(".meta")
        results[module] = {key: status(code) for key, code in codes.items()}
    return results


def score(statuses: dict[str, str]) -> tuple[int, int]:
    """``(killed, checked)`` of one module's mutants."""
    counts = Counter(statuses.values())
    checked = sum(n for s, n in counts.items() if s not in UNCHECKED)
    return sum(counts[s] for s in KILLED), checked


def report(results: dict[str, dict[str, str]], minimum: float) -> tuple[list[str], bool]:
    """The report's lines and whether every module is complete and at least ``minimum`` %."""
    lines, ok = [], True
    for module, statuses in results.items():
        counts = Counter(statuses.values())
        killed, checked = score(statuses)
        percent = 100.0 * killed / checked if checked else 0.0
        unchecked = sum(counts[s] for s in UNCHECKED)
        ok &= checked > 0 and percent >= minimum and not unchecked
        others = ", ".join(f"{n} {s}" for s, n in sorted(counts.items()) if s != "killed")
        lines.append(f"{module}: {percent:.1f} % killed ({killed} of {checked} checked"
                     + (f"; {others}" if others else "") + ")")
        # timeouts are listed too: a hung child (not a failing test) also reads as one
        lines.extend(f"    {s}: {key}" for key, s in sorted(statuses.items())
                     if s == "timeout" or (s not in KILLED and s not in UNCHECKED))
    killed, checked = map(sum, zip(*(score(s) for s in results.values())))
    lines.append(f"all: {100.0 * killed / checked if checked else 0.0:.1f} % killed "
                 f"({killed} of {checked} checked)")
    return lines, ok


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mutants", type=Path, default=Path("mutants"))
    parser.add_argument("--min", type=float, default=85.0, help="lowest acceptable score, in percent")
    args = parser.parse_args(argv)
    results = module_results(args.mutants)
    if not results:
        print(f"{args.mutants}: no mutmut results; run `mutmut run` first", file=sys.stderr)
        return 2
    lines, ok = report(results, args.min)
    print("\n".join(lines))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
