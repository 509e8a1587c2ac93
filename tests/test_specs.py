"""LTLf parser and evaluator, checked against a brute-force oracle of the textbook semantics."""

import itertools
import random

import numpy as np
import pytest

from timid.errors import TimidError
from timid.specs import (TASKS, Binary, Const, FormulaSyntaxError, Prop, Unary, evaluate, get_task,
                         parse, satisfaction)

PROPS = ("a", "b", "c")


def holds(f, trace, i):
    """Textbook LTLf semantics, by quantifying over positions (no recurrences)."""
    n = len(trace)
    if isinstance(f, Prop):
        return f.name in trace[i]
    if isinstance(f, Const):
        return f.value
    if isinstance(f, Unary):
        g, op = f.arg, f.op
        if op == "!":
            return not holds(g, trace, i)
        if op == "X":
            return i + 1 < n and holds(g, trace, i + 1)
        if op == "WX":
            return i + 1 >= n or holds(g, trace, i + 1)
        if op == "F":
            return any(holds(g, trace, j) for j in range(i, n))
        if op == "G":
            return all(holds(g, trace, j) for j in range(i, n))
        if op == "Y":
            return i > 0 and holds(g, trace, i - 1)
        if op == "O":
            return any(holds(g, trace, j) for j in range(0, i + 1))
        if op == "H":
            return all(holds(g, trace, j) for j in range(0, i + 1))
    l, r, op = f.left, f.right, f.op
    if op == "&":
        return holds(l, trace, i) and holds(r, trace, i)
    if op == "|":
        return holds(l, trace, i) or holds(r, trace, i)
    if op == "->":
        return (not holds(l, trace, i)) or holds(r, trace, i)
    if op == "<->":
        return holds(l, trace, i) == holds(r, trace, i)
    if op == "U":
        return any(holds(r, trace, j) and all(holds(l, trace, k) for k in range(i, j)) for j in range(i, n))
    if op == "R":
        return all(holds(r, trace, j) or any(holds(l, trace, k) for k in range(i, j)) for j in range(i, n))
    if op == "S":
        return any(holds(r, trace, j) and all(holds(l, trace, k) for k in range(j + 1, i + 1))
                   for j in range(0, i + 1))
    raise AssertionError(op)


def random_formula(rng, depth):
    if depth == 0 or rng.random() < 0.2:
        return Prop(rng.choice(PROPS)) if rng.random() < 0.9 else Const(rng.random() < 0.5)
    if rng.random() < 0.45:
        return Unary(rng.choice(["!", "X", "WX", "F", "G", "Y", "O", "H"]), random_formula(rng, depth - 1))
    return Binary(rng.choice(["&", "|", "->", "<->", "U", "R", "S"]),
                  random_formula(rng, depth - 1), random_formula(rng, depth - 1))


def random_trace(rng):
    return [{p for p in PROPS if rng.random() < 0.4} for _ in range(rng.randint(1, 7))]


def test_evaluator_matches_brute_force_oracle_on_random_formulas_and_traces():
    rng = random.Random(1234)
    checked = 0
    for _ in range(600):
        formula = random_formula(rng, 4)
        for _ in range(4):
            trace = random_trace(rng)
            got = satisfaction(formula, trace)
            want = np.array([holds(formula, trace, i) for i in range(len(trace))])
            assert (got == want).all(), (str(formula), trace)
            checked += len(trace)
    assert checked > 5000


def test_printed_formulas_parse_back_to_the_same_tree():
    rng = random.Random(7)
    for _ in range(300):
        formula = random_formula(rng, 4)
        assert parse(str(formula)) == formula, str(formula)


def test_precedence_and_aliases():
    assert parse("!lion U ball") == Binary("U", Unary("!", Prop("lion")), Prop("ball"))
    assert parse("a & b | c") == parse("(a && b) || c")
    assert parse("a -> b -> c") == Binary("->", Prop("a"), Binary("->", Prop("b"), Prop("c")))
    assert parse("~a") == parse("!a")
    assert parse("G !(lion & ball)") == Unary("G", Unary("!", Binary("&", Prop("lion"), Prop("ball"))))


@pytest.mark.parametrize("text,position", [("G !(lion &", 10), ("lion $ ball", 5), ("a b", 2),
                                           ("(a U b", 6), ("", 0), ("a & & b", 4)])
def test_syntax_errors_give_the_position(text, position):
    with pytest.raises(FormulaSyntaxError, match=f"position {position}"):
        parse(text)


def test_empty_trace_is_rejected():
    with pytest.raises(ValueError, match="non-empty"):
        evaluate("a", [])


def test_paper_tasks_formulas_and_prompts():
    mutex, ordering = TASKS["mutex"], TASKS["ordering"]
    assert mutex.formula == "G !(lion & ball)"
    assert mutex.prompt == "robot NOT IN lion AND green ball"
    assert mutex.mistake_prompt == "robot IN lion AND green ball"
    assert ordering.formula == "!lion U ball"
    assert ordering.prompt == "robot NOT IN lion UNTIL in green ball"
    assert ordering.mistake_prompt == "robot IN lion BEFORE green ball"


def test_frame_labels_of_the_two_tasks():
    trace = [set(), {"lion"}, {"lion", "ball"}, {"ball"}, {"lion"}]
    assert TASKS["mutex"].frame_labels(trace).tolist() == [0, 0, 1, 0, 0]
    assert TASKS["ordering"].frame_labels(trace).tolist() == [0, 1, 0, 0, 0]
    assert TASKS["ordering"].frame_labels(trace).dtype == np.uint8
    assert not TASKS["mutex"].satisfied(trace) and not TASKS["ordering"].satisfied(trace)
    good = [set(), {"ball"}, set(), {"lion"}]
    assert TASKS["mutex"].satisfied(good) and TASKS["ordering"].satisfied(good)
    assert not TASKS["ordering"].frame_labels(good).any()


def test_mistake_frames_exist_exactly_when_the_task_is_violated():
    """Over every trace of length <= 5: F(mistake) == !task (ordering: unless no object is ever seen)."""
    frames = [frozenset(s) for s in (set(), {"lion"}, {"ball"}, {"lion", "ball"})]
    for n in range(1, 6):
        for trace in itertools.product(frames, repeat=n):
            for task in TASKS.values():
                violated = not task.satisfied(trace)
                present = bool(task.frame_labels(trace).any())
                if task.name == "ordering" and not any(trace):
                    assert violated and not present
                else:
                    assert violated == present, (task.name, trace)


def test_unknown_task_names_the_choices():
    with pytest.raises(TimidError, match="unknown task 'juggling'.*mutex, ordering"):
        get_task("juggling")
