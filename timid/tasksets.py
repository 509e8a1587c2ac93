"""Which tasks a run trains on and which it is tested on, named by one key.

A run's task key is what ``timid train --task`` gives and what its folder is called:

* ``mutex``: one task, trained and tested on it (the paper's setting);
* ``all``: every task of :data:`timid.specs.TASKS` together, one prompt-conditioned
  model, tested on each;
* ``mutex+ordering``: those tasks together (the key of every task is ``all``);
* ``all-but-ordering`` (``--task all --hold-out ordering``): leave one task out,
  trained on the others and tested on the held-out task only, given its prompts.
"""

from __future__ import annotations

from dataclasses import dataclass

from timid.errors import TimidError
from timid.specs import TASKS, get_task

ALL = "all"
JOIN = "+"
BUT = "-but-"


@dataclass(frozen=True)
class TaskSelection:
    """The tasks a run learns from and those it is tested on (in :data:`TASKS` order)."""

    train: tuple[str, ...]
    test: tuple[str, ...]

    @property
    def single(self) -> str | None:
        """The task of a one-task run (trained and tested on it), else ``None``."""
        return self.train[0] if self.train == self.test and len(self.train) == 1 else None

    @property
    def held_out(self) -> str | None:
        """The task tested on but never trained on (leave-one-task-out), else ``None``."""
        unseen = [t for t in self.test if t not in self.train]
        return unseen[0] if unseen else None

    @property
    def tasks(self) -> tuple[str, ...]:
        """Every task the run has prompts for: trained or tested on."""
        return tuple(t for t in TASKS if t in self.train or t in self.test)

    @property
    def key(self) -> str:
        held = self.held_out
        if held is None:
            return _set_key(self.train)
        return f"{_set_key(tuple(t for t in TASKS if t in self.train or t == held))}{BUT}{held}"


def _set_key(tasks: tuple[str, ...]) -> str:
    return ALL if len(tasks) > 1 and set(tasks) == set(TASKS) else JOIN.join(tasks)


def _task_set(text: str, where: str) -> tuple[str, ...]:
    if text == ALL:
        return tuple(TASKS)
    names = [name.strip() for name in text.replace(",", JOIN).split(JOIN)]
    for name in names:
        if not name:
            raise TimidError(f"{where}: empty task name in {text!r}")
        get_task(name)  # unknown: the choices named
    if len(set(names)) != len(names):
        raise TimidError(f"{where}: a task is named twice in {text!r}")
    return tuple(t for t in TASKS if t in names)


def select(task: str, hold_out: str | None = None) -> TaskSelection:
    """The selection of ``--task`` (one task, ``all``, or names joined by ``+`` or ``,``) and
    ``--hold-out`` (a task of that set, left out of training and the only one tested)."""
    tasks = _task_set(task, "--task")
    if hold_out is None:
        return TaskSelection(tasks, tasks)
    get_task(hold_out)
    if hold_out not in tasks:
        raise TimidError(f"--hold-out {hold_out!r} is not among the tasks of --task {task!r} "
                         f"({', '.join(tasks)})")
    rest = tuple(t for t in tasks if t != hold_out)
    if not rest:
        raise TimidError(f"--hold-out {hold_out!r} leaves no task to train on (--task {task!r})")
    return TaskSelection(rest, (hold_out,))


def parse(key: str) -> TaskSelection:
    """The selection a run's task key names (the inverse of :attr:`TaskSelection.key`)."""
    base, _, held = key.partition(BUT)
    return select(base, held or None)
