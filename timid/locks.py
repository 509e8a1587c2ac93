"""One process at a time: a lock per dataset (generate, extract) and per run folder (train).

A lock is a :class:`filelock.SoftFileLock`, a file holding its holder's pid,
removed on release; one left by a killed process (its pid no longer runs on
this host) is taken over. A second process is told who holds it
(:class:`Busy`, exit status 1) or, with ``wait``, waits for it. The ranks a
DDP launcher starts run under their parent's lock and take none.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import filelock

from timid import paths
from timid.errors import EXIT_ENVIRONMENT, TimidError

RANK_VARIABLES = ("RANK", "LOCAL_RANK", "NODE_RANK")


class Busy(TimidError):
    """Another process holds the lock: the message names it and the lock file."""

    exit_code = EXIT_ENVIRONMENT


def dataset_lock(dataset: str, root=None) -> Path:
    """``<data root>/.<dataset>.lock``: held while a dataset or its features are written."""
    return paths.data_root(root) / f".{paths.check_name(dataset, 'dataset')}.lock"


def run_lock(out_dir: str | os.PathLike) -> Path:
    """``.<run>.lock`` beside a run folder (outside it: ``--force`` replaces the folder)."""
    out_dir = Path(out_dir).absolute()
    return out_dir.parent / f".{out_dir.name}.lock"


@contextmanager
def exclusive(lock_path: str | os.PathLike, what: str, wait: bool = False) -> Iterator[None]:
    """Hold ``lock_path`` while ``what`` (a dataset, a run folder) is written."""
    if any(os.environ.get(name, "0") != "0" for name in RANK_VARIABLES):
        yield
        return
    lock_path = Path(lock_path)
    lock_path.parent.mkdir(parents=True, exist_ok=True)
    lock = filelock.SoftFileLock(lock_path)
    try:
        lock.acquire(timeout=0)
    except filelock.Timeout:
        holder = f"process {lock.pid}" if lock.pid else "another process"
        if not wait:
            raise Busy(f"{what}: in use by {holder} (lock {lock_path}); let it finish, or pass "
                       "--wait to wait for it") from None
        print(f"note: {what}: waiting for {holder} (lock {lock_path})", file=sys.stderr, flush=True)
        lock.acquire(timeout=-1)
    try:
        yield
    finally:
        lock.release()
