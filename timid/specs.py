"""The task catalogue: each task's LTLf formula (:mod:`timid.ltl`), its mistake formula
and their prompts.

Frame labels. Each :class:`Task` has the task formula φ and a *mistake
formula* M, over the present and the past (and for response and deadline the
future: an unanswered visit shows only later). The mistake is present
at frame ``i`` exactly when M holds at position ``i``:

* mutex, φ = ``G !(lion & ball)``, M = ``lion & ball``: the frames where the
  lion and the ball are visited at the same time.
* ordering, φ = ``!lion U ball``, M = ``lion & !O ball``: the frames where a
  robot is at the lion while the ball has not been visited yet (the ball being
  visited in the same frame counts as visited).

Beyond the paper, from the same objects (``lion2``: at least two robots at the
lion, :mod:`timid.sim.propositions`):

* response, φ = ``G(lion -> F ball)``, M = ``lion & G !ball``: the frames at the
  lion after which the ball is never visited (an unanswered visit).
* deadline, φ = ``G(lion -> F[0,8s] ball)``, M = ``lion & !F[0,8s] ball``: the
  frames at the lion not followed by the ball within :data:`DEADLINE` (8 s): a
  later ball visit answers a lion visit when it starts within 8 s of its start.
* absence, φ = ``G(ball -> G !lion)``, M = ``lion & O ball``: the frames at the
  lion once the ball has been visited (in the same frame included).
* exclusive, φ = ``G !lion2``, M = ``lion2``: the frames with two robots or more
  at the lion.

``F M`` is equivalent to ``!φ`` for mutex and exclusive (φ = ``G !M``), and by
duality for three more: ``!G(lion -> F ball)`` is ``F(lion & G !ball)``, the same
with ``F[0,8s]`` for deadline, and ``!G(ball -> G !lion)`` is ``F(ball & F lion)``,
a lion frame at or after a ball frame, which is ``F(lion & O ball)``.

The robot-arm domain (:mod:`timid.sim.arm`) has its own propositions: grasp, φ =
``G (due -> held)``, M = ``due & !held``: the frames in which the arm should hold
the food (carrying or lowering it) and does not; ``F M`` is ``!φ``. For ordering
the two differ only on traces where neither object is ever visited (φ fails
because the ball is never reached, yet no frame shows the mistake); the dataset
generator keeps no such execution, so video label and frame labels always agree.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from timid.errors import TimidError
from timid.ltl import Formula, Trace, evaluate, parse, propositions, satisfaction


@dataclass(frozen=True)
class Task:
    """A task: its LTLf formula, the formula of its mistake, and their prompts."""

    name: str
    formula: str
    mistake_formula: str
    prompt: str
    mistake_prompt: str
    description: str = ""
    parsed: Formula = field(init=False, repr=False, compare=False)
    parsed_mistake: Formula = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "parsed", parse(self.formula))
        object.__setattr__(self, "parsed_mistake", parse(self.mistake_formula))

    @cached_property
    def propositions(self) -> frozenset[str]:
        return propositions(self.parsed) | propositions(self.parsed_mistake)

    def satisfied(self, trace: Trace, fps: float | None = None) -> bool:
        """Does the execution comply with the task (``fps``: for windows in seconds)."""
        return evaluate(self.parsed, trace, fps)

    def frame_labels(self, trace: Trace, fps: float | None = None) -> np.ndarray:
        """uint8 per frame: 1 where the mistake formula holds (the mistake is present)."""
        return satisfaction(self.parsed_mistake, trace, fps).astype(np.uint8)


DEADLINE = 8.0  # seconds: the deadline task's window (stays at an object last 2 to 6 s)

TASKS: dict[str, Task] = {
    "mutex": Task(
        name="mutex",
        formula="G !(lion & ball)",
        mistake_formula="lion & ball",
        prompt="robot NOT IN lion AND green ball",
        mistake_prompt="robot IN lion AND green ball",
        description="Mutual exclusion: the robots never visit the lion and the ball at the same time.",
    ),
    "ordering": Task(
        name="ordering",
        formula="!lion U ball",
        mistake_formula="lion & !O ball",
        prompt="robot NOT IN lion UNTIL in green ball",
        mistake_prompt="robot IN lion BEFORE green ball",
        description="Sequential ordering: the ball is visited before any robot visits the lion.",
    ),
    "response": Task(
        name="response",
        formula="G(lion -> F ball)",
        mistake_formula="lion & G !ball",
        prompt="robot IN lion THEN EVENTUALLY in green ball",
        mistake_prompt="robot IN lion AND NEVER AFTER in green ball",
        description="Response: every visit to the lion is followed by a visit to the ball.",
    ),
    "deadline": Task(
        name="deadline",
        formula=f"G(lion -> F[0,{DEADLINE:g}s] ball)",
        mistake_formula=f"lion & !F[0,{DEADLINE:g}s] ball",
        prompt=f"robot IN lion THEN in green ball WITHIN {DEADLINE:g} seconds",
        mistake_prompt=f"robot IN lion AND NOT in green ball WITHIN {DEADLINE:g} seconds",
        description=f"Bounded response: the ball is visited within {DEADLINE:g} s of every moment "
                    "a robot is at the lion.",
    ),
    "absence": Task(
        name="absence",
        formula="G(ball -> G !lion)",
        mistake_formula="lion & O ball",
        prompt="robot NOT IN lion AFTER green ball",
        mistake_prompt="robot IN lion AFTER green ball",
        description="Absence after an event: no robot visits the lion once the ball has been visited.",
    ),
    "exclusive": Task(
        name="exclusive",
        formula="G !lion2",
        mistake_formula="lion2",
        prompt="robot IN lion ALONE",
        mistake_prompt="robot IN lion WITH another robot",
        description="Exclusive access: never two robots at the lion at once.",
    ),
    # the robot-arm domain (timid.sim.arm.labels): "due" while the script carries or lowers the
    # food, "held" while both fingers touch it and it is lifted
    "grasp": Task(
        name="grasp",
        formula="G (due -> held)",
        mistake_formula="due & !held",
        prompt="robot grabs the food",
        mistake_prompt="robot does not grab the food",
        description="Execution: the arm grabs the food and holds it while carrying it to the bowl.",
    ),
}


def check_propositions(task: Task, known: Iterable[str],
                       derived: Mapping[str, Iterable[str]] | None = None) -> Task:
    """Raise a :class:`TimidError` when a formula of ``task`` mentions a proposition neither in
    ``known`` nor among the ``derived`` ones (named by kind, such as per-robot forms)."""
    known = sorted(known)
    derived = {kind: list(names) for kind, names in (derived or {}).items()}
    allowed = set(known).union(*derived.values())
    for what, text, formula in (("formula", task.formula, task.parsed),
                                ("mistake formula", task.mistake_formula, task.parsed_mistake)):
        unknown = sorted(propositions(formula) - allowed)
        if unknown:
            also = "".join(f"; {kind}: {', '.join(names)}" for kind, names in derived.items())
            raise TimidError(f"task {task.name}: {what} {text!r} uses unknown proposition "
                             f"{unknown[0]!r} (known: {', '.join(known)}){also}")
    return task


def get_task(name: str) -> Task:
    """The task called ``name``; a :class:`TimidError` naming the choices otherwise."""
    try:
        return TASKS[name]
    except KeyError:
        raise TimidError(f"unknown task {name!r} (choose from: {', '.join(TASKS)})") from None
