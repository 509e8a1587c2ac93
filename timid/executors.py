"""Where independent jobs run: this machine's processes, or the workers of a Dask cluster.

Generation (an episode a job), extraction (a video a job) and the experiment grid (a
training cell a job) hand an :class:`Executor` a module-level function and a list of
argument tuples, and get ``(index, result)`` pairs back as the jobs finish; the first job
that raises cancels those not started and is raised. What a job writes, it writes itself,
atomically, so which process ran it does not change the data.

- :class:`LocalExecutor`: a spawn pool of ``workers`` processes on this machine (one job
  after the other in this process when ``workers`` is 1), the default.
- :class:`DaskExecutor`: the workers of a running ``distributed`` scheduler
  (``dask scheduler`` on one machine, ``dask worker tcp://HOST:8786`` on each other). The
  workers must have this package installed and see the data root at the same path (a
  shared file system). A job whose worker is lost is run again on another one by the
  scheduler; only a job that keeps killing its workers fails (Dask's ``KilledWorker``).
  Dask's workers start with one OpenMP thread (its ``pre-spawn-environ``), so a job is one
  core's work.

Dask rather than Ray: a pure-Python wheel (Ray brings its own binary object store and
dashboard), a cluster started by two shell commands or by dask-jobqueue on SLURM/PBS, a
scheduler that reruns a lost worker's jobs by itself, and a ``LocalCluster`` with which the
tests run a real two-worker cluster on this machine in seconds.
"""

from __future__ import annotations

import multiprocessing
import os
import uuid
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager, nullcontext
from typing import Any

from timid.errors import TimidError

#: The executors a command can name (``--executor``).
KINDS = ("local", "dask")
#: The scheduler the experiment grid sends its cells to when it is set (``timid reproduce
#: --executor dask --address ADDRESS`` sets it for the notebooks it runs).
SCHEDULER_VARIABLE = "TIMID_SCHEDULER"
CONNECT_SECONDS = 10

Calls = Sequence[tuple]


class Executor:
    """Runs ``function(*args)`` for each ``args`` of ``calls``."""

    #: jobs that run at once
    slots: int = 1

    def run(self, function: Callable[..., Any], calls: Calls) -> Iterator[tuple[int, Any]]:
        raise NotImplementedError

    def close(self) -> None:
        """Release what the executor holds (a connection); it stays usable until then."""

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _call_indexed(packed: tuple) -> tuple[int, Any]:
    index, function, args = packed
    return index, function(*args)


class LocalExecutor(Executor):
    """``workers`` spawned processes of this machine, each started by ``initializer(*initargs)``;
    with one worker, the jobs run in this process (no initializer). On the way out (a failure,
    or SystemExit) the pool is terminated, its workers with it."""

    def __init__(self, workers: int = 1, initializer: Callable | None = None,
                 initargs: tuple = (), chunk: int = 1) -> None:
        if int(workers) < 1:
            raise TimidError(f"workers must be at least 1, not {workers}")
        self.slots = int(workers)
        self.initializer, self.initargs, self.chunk = initializer, initargs, chunk

    def run(self, function, calls):
        packed = [(index, function, args) for index, args in enumerate(calls)]
        if self.slots == 1 or len(packed) < 2:
            yield from map(_call_indexed, packed)
            return
        context = multiprocessing.get_context("spawn")
        with context.Pool(min(self.slots, len(packed)), initializer=self.initializer,
                          initargs=self.initargs) as pool:
            yield from pool.imap_unordered(_call_indexed, packed, chunksize=self.chunk)
            pool.close()  # the workers end by themselves: no SIGTERM (and its SystemExit
            pool.join()   # report) from the pool's terminate() on the way out


class DaskExecutor(Executor):
    """The workers of the ``distributed`` scheduler at ``address`` (``tcp://HOST:PORT``).
    Connects at once: an address nothing answers on is a :class:`TimidError` before any job."""

    def __init__(self, address: str, timeout: float = CONNECT_SECONDS) -> None:
        from distributed import Client

        self.address = address
        try:
            self.client = Client(address, timeout=f"{timeout}s", set_as_default=False)
        except (OSError, TimeoutError, ValueError, TypeError) as err:
            reason = str(err).splitlines()[0] if str(err) else type(err).__name__
            raise TimidError(f"dask scheduler {address}: cannot connect ({reason})") from None
        workers = self.client.scheduler_info(n_workers=-1)["workers"].values()
        self.slots = max(1, sum(int(w.get("nthreads", 1)) for w in workers))

    def run(self, function, calls):
        from distributed import as_completed

        batch = uuid.uuid4().hex[:8]
        name = getattr(function, "__name__", "job")
        futures = [self.client.submit(function, *args, key=f"{name}-{batch}-{index}", pure=False)
                   for index, args in enumerate(calls)]
        order = {future.key: index for index, future in enumerate(futures)}
        try:
            for future in as_completed(futures, loop=self.client.loop):
                yield order[future.key], future.result()  # a job's error is raised here
        finally:
            self.client.cancel([f for f in futures if not f.done()])

    def close(self) -> None:
        self.client.close()


def executor_for(kind: str = "local", address: str | None = None, workers: int = 1,
                 **local: Any) -> Executor:
    """The executor a command names: ``local`` with ``workers`` processes (``local``: the
    rest of :class:`LocalExecutor`'s arguments), or ``dask`` at ``address``."""
    if kind == "local":
        if address:
            raise TimidError("--address: the scheduler of --executor dask; the local executor has none")
        return LocalExecutor(workers, **local)
    if kind == "dask":
        if not address:
            raise TimidError("--executor dask needs --address tcp://HOST:PORT (the scheduler's)")
        return DaskExecutor(address)
    raise TimidError(f"unknown executor {kind!r} (choose from: {', '.join(KINDS)})")


def scheduler_from_environment() -> str | None:
    """The scheduler address in ``$TIMID_SCHEDULER``, or ``None`` when it is not set."""
    return os.environ.get(SCHEDULER_VARIABLE) or None


@contextmanager
def chosen(executor: Executor | None, local: Callable[[], Executor | None] = lambda: None
           ) -> Iterator[Executor | None]:
    """``executor`` when one is given (the caller closes it); else the Dask scheduler's of
    ``$TIMID_SCHEDULER`` when set, else ``local()`` (``None``: the caller's own way), closed
    on the way out."""
    if executor is not None:
        yield executor
        return
    address = scheduler_from_environment()
    made = DaskExecutor(address) if address else local()
    with made or nullcontext():
        yield made
