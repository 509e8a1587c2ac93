"""The LTLf language: linear temporal logic over *finite* traces, parsed and evaluated.

A trace is a sequence of frames, each the set of atomic propositions true in
that frame (``{"lion"}``: some robot is near the lion). A formula is parsed
from text and evaluated at every position ``i`` of a trace of length ``n``:

* ``X f`` (strong next): ``i + 1 < n`` and ``f`` at ``i + 1``; ``WX f`` (weak
  next): ``i + 1 == n`` or ``f`` at ``i + 1``.
* ``F f``: ``f`` at some ``j >= i``; ``G f``: ``f`` at every ``j >= i``.
* ``f U g``: ``g`` at some ``j >= i`` and ``f`` at every ``k`` in ``[i, j)``;
  ``f R g`` is ``!(!f U !g)``.
* Bounded: ``F[a,b] f``: ``f`` at some ``j`` in ``[i + a, i + b]`` with ``j < n``;
  ``G[a,b] f``: at every such ``j`` (``!F[a,b] !f``). A bound is a whole number of
  frames (``F[0,40] f``) or of seconds (``F[0,5s] f``), resolved with the trace's
  fps: a window in seconds holds the frames whose offset from ``i`` lies in it
  (``[a, b]`` seconds is frames ``ceil(a fps)`` to ``floor(b fps)``).
* Past operators: ``Y f`` (yesterday): ``i > 0`` and ``f`` at ``i - 1``;
  ``O f`` (once): ``f`` at some ``j <= i``; ``H f`` (historically): at every
  ``j <= i``; ``f S g`` (since): ``g`` at some ``j <= i`` and ``f`` at every
  ``k`` in ``(j, i]``.

A trace satisfies a formula when the formula holds at position 0.

The tasks written in it, with their mistakes and prompts, are :mod:`timid.specs`.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from timid.errors import TimidError

Trace = Sequence[Iterable[str]]


class FormulaSyntaxError(ValueError):
    """Text that is not a formula; the message gives the character position."""


@dataclass(frozen=True)
class Prop:
    name: str

    def __str__(self) -> str:
        return self.name


@dataclass(frozen=True)
class Const:
    value: bool

    def __str__(self) -> str:
        return "true" if self.value else "false"


@dataclass(frozen=True)
class Unary:
    op: str  # one of UNARY_OPS
    arg: Formula

    def __str__(self) -> str:
        return f"{self.op}{'' if self.op == '!' else ' '}{_wrap(self.arg)}"


@dataclass(frozen=True)
class Binary:
    op: str  # one of BINARY_OPS
    left: Formula
    right: Formula

    def __str__(self) -> str:
        return f"{_wrap(self.left)} {self.op} {_wrap(self.right)}"


@dataclass(frozen=True)
class Bound:
    """One end of a window: a number of frames, or of seconds (resolved with the trace's fps)."""

    value: float
    seconds: bool = False

    def __post_init__(self) -> None:
        if self.value < 0 or (not self.seconds and self.value != int(self.value)):
            raise FormulaSyntaxError(f"a bound is a whole number of frames or a number of seconds "
                                     f"such as 2.5s, >= 0; got {self}")

    def __str__(self) -> str:
        return f"{self.value:g}{'s' if self.seconds else ''}"

    def frames(self, fps: float | None, upper: bool) -> int:
        """The bound in frames: seconds cover the frames whose offset lies in the window
        (a lower bound rounds up, an upper bound down)."""
        if not self.seconds:
            return int(self.value)
        if fps is None:
            raise TimidError(f"a bound in seconds ({self}) needs the trace's fps")
        frames = self.value * fps
        return math.floor(frames + 1e-9) if upper else math.ceil(frames - 1e-9)


@dataclass(frozen=True)
class Bounded:
    op: str  # one of BOUNDED_OPS
    low: Bound
    high: Bound
    arg: Formula

    def __post_init__(self) -> None:
        if self.low.seconds == self.high.seconds and self.low.value > self.high.value:
            raise FormulaSyntaxError(f"empty window [{self.low},{self.high}]: the lower bound is "
                                     "above the upper one")

    def __str__(self) -> str:
        return f"{self.op}[{self.low},{self.high}] {_wrap(self.arg)}"


Formula = Prop | Const | Unary | Bounded | Binary

UNARY_OPS = ("!", "X", "WX", "F", "G", "Y", "O", "H")
BOUNDED_OPS = ("F", "G")
BINARY_OPS = ("&", "|", "->", "<->", "U", "R", "S")


def _wrap(formula: Formula) -> str:
    return f"({formula})" if isinstance(formula, Binary) else str(formula)


def propositions(formula: Formula) -> frozenset[str]:
    """The atomic propositions a formula mentions."""
    if isinstance(formula, Prop):
        return frozenset([formula.name])
    if isinstance(formula, Const):
        return frozenset()
    if isinstance(formula, Unary | Bounded):
        return propositions(formula.arg)
    return propositions(formula.left) | propositions(formula.right)


# ---------------------------------------------------------------------------
# Parser: precedence from loosest to tightest: <->, -> (right), |, &, U R S
# (right), unary operators. Operators also accept the spellings && || ~ !.
# A window ``[a,b]`` right after F or G makes it bounded.

_TOKEN = re.compile(
    r"\s*(?:(?P<op><->|->|&&|\|\||[()!~&|])|(?P<window>\[[^\[\]]*\])|(?P<word>[A-Za-z_][A-Za-z0-9_]*))"
)
_NUMBER = r"\s*(\d+(?:\.\d*)?)(s?)\s*"
_WINDOW = re.compile(rf"\[{_NUMBER},{_NUMBER}\]")
_ALIASES = {"&&": "&", "||": "|", "~": "!"}
_UNARY_WORDS = {"X", "WX", "F", "G", "Y", "O", "H"}
_BINARY_WORDS = {"U", "R", "S"}


def _tokenize(text: str) -> list[tuple[str, str, int]]:
    tokens, pos = [], 0
    while pos < len(text):
        if text[pos:].strip() == "":
            break
        match = _TOKEN.match(text, pos)
        if not match:
            bad = pos + len(text[pos:]) - len(text[pos:].lstrip())
            raise FormulaSyntaxError(
                f"unexpected character {text[bad]!r} at position {bad} in {text!r}")
        kind = next(k for k in ("op", "window", "word") if match.group(k))
        start = match.start(kind)
        if kind == "op":
            tokens.append(("op", _ALIASES.get(match.group("op"), match.group("op")), start))
        elif kind == "window":
            tokens.append(("window", match.group("window"), start))
        else:
            word = match.group("word")
            kind = "op" if word in _UNARY_WORDS | _BINARY_WORDS else "word"
            tokens.append((kind, word, start))
        pos = match.end()
    tokens.append(("end", "", len(text)))
    return tokens


class _Parser:
    def __init__(self, text: str):
        self.text = text
        self.tokens = _tokenize(text)
        self.index = 0

    def peek(self) -> tuple[str, str, int]:
        return self.tokens[self.index]

    def take(self) -> tuple[str, str, int]:
        token = self.tokens[self.index]
        self.index += 1
        return token

    def fail(self, what: str) -> FormulaSyntaxError:
        kind, value, pos = self.peek()
        found = "end of text" if kind == "end" else repr(value)
        return FormulaSyntaxError(f"expected {what} at position {pos}, found {found} in {self.text!r}")

    def parse(self) -> Formula:
        formula = self.equivalence()
        if self.peek()[0] != "end":
            raise self.fail("an operator or end of text")
        return formula

    def equivalence(self) -> Formula:
        left = self.implication()
        while self.peek()[1] == "<->" and self.peek()[0] == "op":
            self.take()
            left = Binary("<->", left, self.implication())
        return left

    def implication(self) -> Formula:
        left = self.disjunction()
        if self.peek()[1] == "->" and self.peek()[0] == "op":
            self.take()
            return Binary("->", left, self.implication())
        return left

    def disjunction(self) -> Formula:
        left = self.conjunction()
        while self.peek()[1] == "|" and self.peek()[0] == "op":
            self.take()
            left = Binary("|", left, self.conjunction())
        return left

    def conjunction(self) -> Formula:
        left = self.temporal()
        while self.peek()[1] == "&" and self.peek()[0] == "op":
            self.take()
            left = Binary("&", left, self.temporal())
        return left

    def temporal(self) -> Formula:
        left = self.unary()
        if self.peek()[0] == "op" and self.peek()[1] in _BINARY_WORDS:
            op = self.take()[1]
            return Binary(op, left, self.temporal())
        return left

    def unary(self) -> Formula:
        kind, value, _ = self.peek()
        if kind == "op" and (value == "!" or value in _UNARY_WORDS):
            self.take()
            if value in BOUNDED_OPS and self.peek()[0] == "window":
                low, high = self.window()
                return Bounded(value, low, high, self.unary())
            return Unary(value, self.unary())
        if kind == "op" and value == "(":
            self.take()
            inner = self.equivalence()
            if self.peek()[1] != ")":
                raise self.fail("')'")
            self.take()
            return inner
        if kind == "word":
            self.take()
            if value in ("true", "false"):
                return Const(value == "true")
            return Prop(value)
        raise self.fail("a proposition, '(' or a unary operator")

    def window(self) -> tuple[Bound, Bound]:
        _, text, pos = self.take()
        match = _WINDOW.fullmatch(text)
        if not match:
            raise FormulaSyntaxError(f"expected a window such as [0,8] (frames) or [0,2.5s] (seconds) "
                                     f"at position {pos}, found {text!r} in {self.text!r}")
        low, low_unit, high, high_unit = match.groups()
        try:
            return Bound(float(low), low_unit == "s"), Bound(float(high), high_unit == "s")
        except FormulaSyntaxError as err:
            raise FormulaSyntaxError(f"{err} at position {pos} in {self.text!r}") from None


def parse(text: str) -> Formula:
    """Parse an LTLf formula such as ``G !(lion & ball)`` or ``!lion U ball``."""
    if not isinstance(text, str):
        raise FormulaSyntaxError(f"a formula must be text, got {type(text).__name__}")
    return _Parser(text).parse()


# ---------------------------------------------------------------------------
# Evaluation: one boolean per position, computed bottom-up with the
# recurrences of each operator (linear in the trace length).


def _frames(trace: Trace) -> list[frozenset[str]]:
    frames = [frozenset(frame) for frame in trace]
    if not frames:
        raise ValueError("LTLf is defined on non-empty traces; got an empty trace")
    return frames


def satisfaction(formula: Formula | str, trace: Trace, fps: float | None = None) -> np.ndarray:
    """Boolean array: does ``formula`` hold at each position of ``trace``
    (``fps`` resolves windows in seconds; a formula without them needs none)."""
    if isinstance(formula, str):
        formula = parse(formula)
    return _sat(formula, _frames(trace), fps)


def _within(a: np.ndarray, low: int, high: int) -> np.ndarray:
    """At each i: does ``a`` hold at some j in [i + low, i + high] (and j < n)."""
    n = len(a)
    counts = np.concatenate([[0], np.cumsum(a)])
    start = np.minimum(np.arange(n) + low, n)
    end = np.minimum(np.arange(n) + max(high, low - 1) + 1, n)
    return counts[end] - counts[start] > 0


def _sat(formula: Formula, frames: list[frozenset[str]], fps: float | None) -> np.ndarray:
    n = len(frames)
    if isinstance(formula, Prop):
        return np.array([formula.name in frame for frame in frames], dtype=bool)
    if isinstance(formula, Const):
        return np.full(n, formula.value, dtype=bool)
    if isinstance(formula, Bounded):
        a = _sat(formula.arg, frames, fps)
        low, high = formula.low.frames(fps, upper=False), formula.high.frames(fps, upper=True)
        if formula.op == "F":
            return _within(a, low, high)
        if formula.op == "G":
            return ~_within(~a, low, high)
        raise ValueError(f"unknown bounded operator {formula.op!r}")
    if isinstance(formula, Unary):
        a = _sat(formula.arg, frames, fps)
        op = formula.op
        if op == "!":
            return ~a
        if op == "X":
            return np.append(a[1:], False)
        if op == "WX":
            return np.append(a[1:], True)
        if op == "F":
            return np.logical_or.accumulate(a[::-1])[::-1]
        if op == "G":
            return np.logical_and.accumulate(a[::-1])[::-1]
        if op == "Y":
            return np.insert(a[:-1], 0, False)
        if op == "O":
            return np.logical_or.accumulate(a)
        if op == "H":
            return np.logical_and.accumulate(a)
        raise ValueError(f"unknown unary operator {op!r}")
    a, b = _sat(formula.left, frames, fps), _sat(formula.right, frames, fps)
    op = formula.op
    if op == "&":
        return a & b
    if op == "|":
        return a | b
    if op == "->":
        return ~a | b
    if op == "<->":
        return a == b
    if op in ("U", "R"):
        if op == "R":  # f R g == !(!f U !g)
            a, b = ~a, ~b
        out = np.zeros(n, dtype=bool)
        following = False
        for i in range(n - 1, -1, -1):
            following = b[i] or (a[i] and following)
            out[i] = following
        return ~out if op == "R" else out
    if op == "S":
        out = np.zeros(n, dtype=bool)
        previous = False
        for i in range(n):
            previous = b[i] or (a[i] and previous)
            out[i] = previous
        return out
    raise ValueError(f"unknown binary operator {op!r}")


def evaluate(formula: Formula | str, trace: Trace, fps: float | None = None) -> bool:
    """Does the finite ``trace`` satisfy ``formula`` (at its first position)."""
    return bool(satisfaction(formula, trace, fps)[0])
