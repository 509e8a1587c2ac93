"""Which tasks a run trains on and which it is tested on, named by one key.

A run's task key is what ``timid train --task`` gives and what its folder is called:

* ``mutex``: one task, trained and tested on it (the paper's setting);
* ``all``: every task the dataset holds together, one prompt-conditioned model,
  tested on each;
* ``mutex+ordering``: those tasks together (the key of every task of the dataset is ``all``);
* ``all-but-ordering`` (``--task all --hold-out ordering``): leave one task out,
  trained on the others and tested on the held-out task only, given its prompts.

``all`` is relative: it stands for the ``available`` tasks, those of the dataset
(:func:`timid.data.dataset_tasks`) when training, those a checkpoint has prompts
for when testing it. A key that names its tasks needs no ``available``; one that
says ``all`` does. So ``all`` on a dataset of mutex and ordering is the key it has
always been, whatever else the task library holds.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass

from timid.errors import TimidError
from timid.specs import TASKS, get_task

ALL = "all"
JOIN = "+"
BUT = "-but-"


@dataclass(frozen=True)
class TaskSelection:
    """The tasks a run learns from and those it is tested on (in :data:`TASKS` order), and
    the tasks ``all`` stands for (``None``: not known, a key names its tasks)."""

    train: tuple[str, ...]
    test: tuple[str, ...]
    available: tuple[str, ...] | None = None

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
            return self._set_key(self.train)
        return f"{self._set_key(tuple(t for t in TASKS if t in self.train or t == held))}{BUT}{held}"

    def _set_key(self, tasks: tuple[str, ...]) -> str:
        whole = self.available is not None and set(tasks) == set(self.available)
        return ALL if len(tasks) > 1 and whole else JOIN.join(tasks)


def _task_set(text: str, where: str, available: tuple[str, ...] | None) -> tuple[str, ...]:
    if text == ALL:
        if available is None:
            raise TimidError(f"{where} {ALL}: which tasks it stands for depends on the dataset; "
                             "none was given")
        return available
    names = [name.strip() for name in text.replace(",", JOIN).split(JOIN)]
    for name in names:
        if not name:
            raise TimidError(f"{where}: empty task name in {text!r}")
        get_task(name)  # unknown: the choices named
        if available is not None and name not in available:
            raise TimidError(f"{where}: the dataset holds no task {name!r} "
                             f"(it holds: {', '.join(available)})")
    if len(set(names)) != len(names):
        raise TimidError(f"{where}: a task is named twice in {text!r}")
    return tuple(t for t in TASKS if t in names)


def _ordered(available: Iterable[str] | None) -> tuple[str, ...] | None:
    if available is None:
        return None
    available = set(available)
    return tuple(t for t in TASKS if t in available) + tuple(sorted(available - set(TASKS)))


def select(task: str, hold_out: str | None = None,
           available: Iterable[str] | None = None) -> TaskSelection:
    """The selection of ``--task`` (one task, ``all``, or names joined by ``+`` or ``,``) and
    ``--hold-out`` (a task of that set, left out of training and the only one tested);
    ``available``: the tasks ``all`` stands for, and the only ones a key may name."""
    available = _ordered(available)
    tasks = _task_set(task, "--task", available)
    if hold_out is None:
        return TaskSelection(tasks, tasks, available)
    get_task(hold_out)
    if hold_out not in tasks:
        raise TimidError(f"--hold-out {hold_out!r} is not among the tasks of --task {task!r} "
                         f"({', '.join(tasks)})")
    rest = tuple(t for t in tasks if t != hold_out)
    if not rest:
        raise TimidError(f"--hold-out {hold_out!r} leaves no task to train on (--task {task!r})")
    return TaskSelection(rest, (hold_out,), available)


def parse(key: str, available: Iterable[str] | None = None) -> TaskSelection:
    """The selection a run's task key names (the inverse of :attr:`TaskSelection.key`)."""
    base, _, held = key.partition(BUT)
    return select(base, held or None, available)


def resolve(key: str, hold_out: str | None, available: Callable[[], Iterable[str]]) -> TaskSelection:
    """:func:`parse` of ``key`` (or :func:`select` with ``hold_out``), checked against the task
    library first, so a bad key is named before ``available()`` (the dataset's tasks) is read;
    a one-task key needs no dataset (what the dataset lacks for it, its data name)."""
    def choose(tasks):
        return parse(key, tasks) if hold_out is None else select(key, hold_out, tasks)

    selection = choose(TASKS)
    return selection if selection.single is not None else choose(available())


def single_task(key: str) -> str | None:
    """The task of a one-task key, else ``None`` (read from the key alone)."""
    return key if key != ALL and JOIN not in key and BUT not in key else None


def held_out_task(key: str) -> str | None:
    """The held-out task of a leave-one-task-out key, else ``None`` (read from the key alone)."""
    return key.partition(BUT)[2] or None
