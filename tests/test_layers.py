"""The package's imports run one way: no module imports one of a higher layer.

Every ``import`` of the package (at module level or inside a function) is read from the
source, and both ends are placed in :data:`LAYERS` by their longest declared prefix. An
import may stay within its entry or go down to a lower layer, never up; two entries of one
layer are independent of each other.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import timid

PACKAGE = Path(timid.__file__).parent

#: Lowest first. Each layer: the modules or packages in it, independent of each other.
LAYERS: list[tuple[str, ...]] = [
    ("timid",),  # the package's own docstring and version
    ("timid.errors",),
    ("timid.io", "timid.paths", "timid.devices", "timid.videoio", "timid.executors"),
    ("timid.locks", "timid.quiet", "timid.checkpointing", "timid.manifest"),
    ("timid.domains",),  # the test domains, shared by the datasets and the release
    ("timid.ltl",),  # the LTLf language
    ("timid.specs",),  # the task catalogue, written in it
    ("timid.tasksets", "timid.checks"),
    ("timid.features",),
    ("timid.metrics", "timid.release"),
    ("timid.data.items",),  # what a model scores
    ("timid.data.sources",),  # where items come from, split for training
    ("timid.data.loaders",),  # their batches as Lightning data
    ("timid.data",),  # the package's names, gathered
    ("timid.predict",),  # a video file's prediction
    ("timid.models",),
    ("timid.twins",),  # runs that learn the same thing
    ("timid.sim.config",),  # the simulation's settings
    ("timid.profiles",),  # composes each stage's settings
    ("timid.sim",),  # its entry points (generate, committed) take a whole profile
    ("timid.monitor",),  # the live monitor's parts (alarm, encoder, stream, validation)
    ("timid.engine",),
    ("timid.monitor.session",),  # a monitoring session loads a checkpoint through the engine
    ("timid.experiments",),
    ("timid.viz",),
    ("timid.benchmarks", "timid.book"),
    ("timid.costs",),  # the cost model reads the benchmarks' unit costs
    ("timid.commands",),
    ("timid.cli",),
]


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported(tree: ast.AST) -> set[str]:
    """The package's modules that ``tree`` imports, ``from timid import x`` as ``timid.x``."""
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names if alias.name.split(".")[0] == "timid"}
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "timid":
            if node.module == "timid":
                found |= {f"timid.{alias.name}" for alias in node.names}
            else:
                found.add(node.module)
    return found


def place(module: str) -> tuple[int, str]:
    """``(layer, entry)`` of the longest declared prefix of ``module``."""
    matches = [(len(entry), rank, entry) for rank, layer in enumerate(LAYERS) for entry in layer
               if module == entry or module.startswith(entry + ".")]
    if not matches:
        raise AssertionError(f"{module} is in no layer of LAYERS")
    _, rank, entry = max(matches)
    return rank, entry


def import_edges() -> list[tuple[str, str]]:
    edges = []
    for path in sorted(PACKAGE.rglob("*.py")):
        source = module_name(path)
        edges += [(source, target) for target in sorted(imported(ast.parse(path.read_text())))]
    return edges


def upward(edges: list[tuple[str, str]]) -> list[str]:
    wrong = []
    for source, target in edges:
        (low, entry), (high, other) = place(target), place(source)
        if low > high or (low == high and entry != other):
            wrong.append(f"{source} imports {target} ({other} is layer {high}, {entry} layer {low})")
    return wrong


def test_every_module_has_a_layer():
    for source, target in import_edges():
        place(source), place(target)


def test_imports_run_down_the_layers_only():
    assert upward(import_edges()) == []


@pytest.mark.parametrize("source, target", [
    ("timid.features.cache", "timid.profiles"),  # a stage reading the profiles that compose it
    ("timid.checks", "timid.features.segments"),  # the file checks sit below the features
    ("timid.metrics", "timid.release"),  # two independent entries of one layer
    ("timid.engine", "timid.monitor.session"),
])
def test_an_import_up_or_across_a_layer_is_found(source, target):
    assert len(upward([(source, target)])) == 1


def test_the_reader_sees_function_level_and_package_imports():
    tree = ast.parse("from timid import paths\ndef f():\n    import timid.engine\n    "
                     "from timid.sim.generate import x\n")
    assert imported(tree) == {"timid.paths", "timid.engine", "timid.sim.generate"}
