"""LTLf parser and evaluator, checked against a brute-force oracle of the textbook semantics."""

import itertools
import re

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from timid.errors import TimidError
from timid.ltl import (
    BINARY_OPS,
    UNARY_OPS,
    Binary,
    Const,
    FormulaSyntaxError,
    Prop,
    Unary,
    evaluate,
    parse,
    propositions,
    satisfaction,
)
from timid.specs import TASKS, Task, check_propositions, get_task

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
    lhs, rhs, op = f.left, f.right, f.op
    if op == "&":
        return holds(lhs, trace, i) and holds(rhs, trace, i)
    if op == "|":
        return holds(lhs, trace, i) or holds(rhs, trace, i)
    if op == "->":
        return (not holds(lhs, trace, i)) or holds(rhs, trace, i)
    if op == "<->":
        return holds(lhs, trace, i) == holds(rhs, trace, i)
    if op == "U":
        return any(holds(rhs, trace, j) and all(holds(lhs, trace, k) for k in range(i, j)) for j in range(i, n))
    if op == "R":
        return all(holds(rhs, trace, j) or any(holds(lhs, trace, k) for k in range(i, j)) for j in range(i, n))
    if op == "S":
        return any(holds(rhs, trace, j) and all(holds(lhs, trace, k) for k in range(j + 1, i + 1))
                   for j in range(0, i + 1))
    raise AssertionError(op)


ATOMS = st.one_of(st.sampled_from(PROPS).map(Prop), st.booleans().map(Const))
FORMULAS = st.recursive(
    ATOMS,
    lambda sub: st.one_of(
        st.builds(Unary, st.sampled_from(UNARY_OPS), sub),
        st.builds(Binary, st.sampled_from(BINARY_OPS), sub, sub)),
    max_leaves=12)
TRACES = st.lists(st.frozensets(st.sampled_from(PROPS)), min_size=1, max_size=8)


@given(FORMULAS, TRACES)
def test_evaluator_matches_brute_force_semantics_at_every_position(formula, trace):
    got = satisfaction(formula, trace)
    want = [holds(formula, trace, i) for i in range(len(trace))]
    assert got.tolist() == want, (str(formula), trace)
    assert evaluate(formula, trace) == want[0]


@given(FORMULAS)
def test_printed_formulas_parse_back_to_the_same_tree(formula):
    assert parse(str(formula)) == formula, str(formula)


def test_the_formula_strategy_draws_every_operator_of_the_semantics():
    """The properties above draw operators from these tuples: none may go missing."""
    assert set(UNARY_OPS) == {"!", "X", "WX", "F", "G", "Y", "O", "H"}
    assert set(BINARY_OPS) == {"&", "|", "->", "<->", "U", "R", "S"}


@pytest.mark.parametrize("text,trace,want", [
    # hand-evaluated positions on a 4-frame trace a, b, ab, {}
    ("X b", ["a", "b", "ab", ""], [1, 1, 0, 0]),
    ("WX b", ["a", "b", "ab", ""], [1, 1, 0, 1]),
    ("a U b", ["a", "b", "ab", ""], [1, 1, 1, 0]),
    ("a R b", ["a", "b", "ab", ""], [0, 1, 1, 0]),
    ("Y a", ["a", "b", "ab", ""], [0, 1, 0, 1]),
    ("b S a", ["a", "b", "ab", ""], [1, 1, 1, 0]),
    ("O b & H !c", ["a", "b", "ab", ""], [0, 1, 1, 1]),
    ("F (a & b)", ["a", "b", "ab", ""], [1, 1, 1, 0]),
    ("G !a", ["a", "b", "ab", ""], [0, 0, 0, 1]),
    # the last frame: an a that no b follows fails U; a b alone keeps R
    ("a U b", ["b", "a"], [1, 0]),
    ("a R b", ["", "b"], [0, 1]),
    ("a S b", ["a", "ab", "a"], [0, 1, 1]),  # the first frame: no b yet, however long a held
])
def test_operators_on_a_hand_evaluated_trace(text, trace, want):
    assert satisfaction(text, [set(frame) for frame in trace]).astype(int).tolist() == want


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
    with pytest.raises(ValueError, match="^LTLf is defined on non-empty traces; got an empty trace$"):
        evaluate("a", [])


def test_surrounding_whitespace_is_ignored():
    assert parse("  a U\tb \n") == Binary("U", Prop("a"), Prop("b"))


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
                violated = not task.satisfied(trace, fps=1)  # fps: the deadline's window in seconds
                present = bool(task.frame_labels(trace, fps=1).any())
                if task.name == "ordering" and not any(trace):
                    assert violated and not present
                else:
                    assert violated == present, (task.name, trace)


def test_unknown_task_names_the_choices():
    with pytest.raises(TimidError, match="unknown task 'juggling'.*mutex, ordering"):
        get_task("juggling")


def test_formulas_print_with_the_fewest_parentheses():
    assert str(parse("!(a & b) U c")) == "!(a & b) U c"
    assert str(parse("X !a | WX b")) == "X !a | WX b"
    assert str(parse("(a | b) & c")) == "(a | b) & c"
    assert str(Unary("!", Const(True))) == "!true" and str(Const(False)) == "false"


def test_error_messages_name_what_was_expected_and_found():
    with pytest.raises(FormulaSyntaxError) as err:
        parse("G !(lion &")
    assert str(err.value) == ("expected a proposition, '(' or a unary operator at position 10, "
                              "found end of text in 'G !(lion &'")
    with pytest.raises(FormulaSyntaxError) as err:
        parse("a b")
    assert str(err.value) == "expected an operator or end of text at position 2, found 'b' in 'a b'"
    with pytest.raises(FormulaSyntaxError) as err:
        parse("(a U b")
    assert str(err.value) == "expected ')' at position 6, found end of text in '(a U b'"
    with pytest.raises(FormulaSyntaxError, match="a formula must be text, got int"):
        parse(3)


@pytest.mark.parametrize("formula,message", [(Unary("?", Prop("a")), "unknown unary operator '?'"),
                                             (Binary("?", Prop("a"), Prop("b")), "unknown binary operator '?'")])
def test_unknown_operators_in_a_tree_are_refused(formula, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        satisfaction(formula, [{"a"}])


def test_a_new_task_parses_its_formulas_and_lists_its_propositions():
    task = Task("visit", "F (lion & X ball)", "G !lion", "p", "m")
    assert task.parsed == parse("F (lion & X ball)") and task.parsed_mistake == parse("G !lion")
    assert task.propositions == frozenset({"lion", "ball"})
    assert propositions(parse("true U (a | !b)")) == frozenset({"a", "b"})
    trace = [set(), {"lion"}, {"ball"}]
    assert task.satisfied(trace) and task.frame_labels(trace).tolist() == [0, 0, 1]
    assert not task.satisfied([{"lion"}]) and task.frame_labels([{"ball"}]).tolist() == [1]


def test_check_propositions_names_the_first_unknown_and_what_is_known():
    known, derived = ["lion", "ball"], {"per robot": ["lion_r1", "ball_r1"], "pairs": ["lion2"]}
    fine = Task("ok", "G !(lion & ball_r1)", "lion & ball_r1", "p", "m")
    assert check_propositions(fine, known, derived) is fine
    assert check_propositions(Task("plain", "G lion", "!lion", "p", "m"), known) is not None
    with pytest.raises(TimidError) as err:
        check_propositions(Task("t", "G !(zz & lion & aa)", "lion", "p", "m"), known, derived)
    assert str(err.value) == ("task t: formula 'G !(zz & lion & aa)' uses unknown proposition 'aa' "
                              "(known: ball, lion); per robot: lion_r1, ball_r1; pairs: lion2")
    with pytest.raises(TimidError) as err:
        check_propositions(Task("u", "G lion", "lion & lion_r1", "p", "m"), known)
    assert str(err.value) == ("task u: mistake formula 'lion & lion_r1' uses unknown proposition "
                              "'lion_r1' (known: ball, lion)")


@pytest.mark.parametrize("text", ["F[0,2.5s] a", "G[3,7] (a | b)", "F[1s,4] !a"])
def test_bounded_formulas_print_their_window_and_units(text):
    assert str(parse(text)) == text
