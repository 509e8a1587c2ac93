"""The generation driver every domain shares: stale data, worker pool, resume, manifest.

A domain gives its jobs and a per-episode function ``run_episode(job,
config, name, root, key) -> Episode`` that writes one episode's files, its
trace last, and reuses them when already finished (:func:`finished_frames`).
:func:`drive` refuses (or, with ``force``, removes) episodes of another
generation key, runs the jobs on an executor (this machine's pool or a Dask cluster,
:mod:`timid.executors`), and writes the manifest, with a sha256 per file, once every
episode is done.
"""

from __future__ import annotations

import ctypes
import hashlib
import shutil
import signal
import tempfile
from collections.abc import Callable, Sequence
from contextlib import contextmanager
from pathlib import Path

from tqdm.auto import tqdm

from timid import paths
from timid.errors import TimidError
from timid.executors import Executor, LocalExecutor, chosen
from timid.io import read_json, sha256_file
from timid.manifest import Episode, Manifest, save_manifest

DATA_PARTS = ("videos", "labels", "traces")


#: Modules of ``timid/sim/`` that decide where, whether and how fast episodes are made, or
#: read them afterwards, but not what an episode holds: outside the generator's digest.
NOT_CONTENT = ("committed.py", "driver.py", "probe.py")


def generator_sources() -> list[Path]:
    """The source a simulated episode depends on: the LTLf language and the task catalogue
    (``timid/ltl.py``, ``timid/specs.py``) and ``timid/sim/*.py`` but :data:`NOT_CONTENT`."""
    package = paths.REPO_ROOT / "timid"
    return [package / "ltl.py", package / "specs.py"] + sorted(
        file for file in (package / "sim").glob("*.py") if file.name not in NOT_CONTENT)


def digest_sources(files: Sequence[Path]) -> str:
    """A short digest of the files' repository paths and contents."""
    digest = hashlib.sha256()
    for file in files:
        digest.update(file.relative_to(paths.REPO_ROOT).as_posix().encode() + b"\0" + file.read_bytes())
    return digest.hexdigest()[:12]


def _raise_exit(signum, frame):
    raise SystemExit(128 + signum)


def _worker_init() -> None:
    """A worker ends when the parent dies (any signal) and cleans its partial files on SIGTERM."""
    signal.signal(signal.SIGTERM, _raise_exit)
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # not Linux: the pool's terminate() on SIGTERM still applies
        pass


@contextmanager
def _terminate_on_sigterm():
    """Turn SIGTERM into SystemExit in the parent, so the worker pool is terminated on the way out."""
    previous = signal.signal(signal.SIGTERM, _raise_exit)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def finished_frames(name: str, episode: str, views, root) -> int | None:
    """The frame count of a finished episode (its trace, labels and every view's video on disk), else None."""
    trace = paths.trace_path(name, episode, root)
    files = [trace, paths.labels_path(name, episode, root)] + [
        paths.video_path(name, episode, view, root) for view in views]
    if not all(f.exists() for f in files):
        return None
    return int(read_json(trace)["n_frames"])


def check_writable(folder: Path) -> None:
    """Fail early, before any work, when ``folder`` cannot be written."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".probe."):
            pass
    except OSError as err:
        raise TimidError(f"{folder}: cannot write the dataset here ({err.strerror or err})") from None


def stale_episodes(name: str, root, key: str) -> list[str]:
    """Episodes on disk of another generation key (config, seed or generator code)."""
    folder = paths.dataset_dir(name, root) / "traces"
    stale = []
    for file in sorted(folder.glob("*.json")) if folder.is_dir() else []:
        if read_json(file).get("generation_key") != key:
            stale.append(file.stem)
    return stale


def _clear_stale(name: str, root: str, key: str, force: bool) -> None:
    stale = stale_episodes(name, root, key)
    base = paths.dataset_dir(name, root)
    if stale and not force:
        raise TimidError(f"{base}: {len(stale)} episodes (e.g. {stale[0]}) were made by another config, seed "
                         "or generator code; rerun with --force to regenerate the dataset, or choose "
                         "another data root")
    if stale:
        for part in DATA_PARTS:
            shutil.rmtree(base / part, ignore_errors=True)
        paths.manifest_path(name, root).unlink(missing_ok=True)


def _run_all(run_episode, calls: list[tuple], executor: Executor, bar) -> list[Episode]:
    records: list[Episode] = []
    with _terminate_on_sigterm():
        for _, record in executor.run(run_episode, calls):
            records.append(record)
            bar.update()
    return records


def local_executor(workers: int | None, chunk: int = 1) -> LocalExecutor:
    """This machine's pool for generation: ``workers`` processes that end with their parent
    and clean their partial files on SIGTERM, ``chunk`` consecutive jobs a worker at once."""
    return LocalExecutor(max(1, int(workers or 1)), initializer=_worker_init, chunk=chunk)


def drive(name: str, jobs: Sequence, run_episode: Callable[..., Episode], config, *, root, key: str,
          seed: int, workers: int | None, code_version: str, manifest_config: dict,
          progress: bool = True, force: bool = False, chunk: int = 1,
          executor: Executor | None = None) -> Manifest:
    """Generate (or finish) dataset ``name`` from ``jobs`` (each with an ``id``); returns its manifest.

    ``run_episode`` must be a module-level function (the pool pickles it); it
    gets ``(job, config, name, root, key)`` with ``root`` the resolved data root.
    The jobs run on ``executor`` (default: :func:`~timid.executors.chosen`'s, this machine's
    :func:`local_executor` of ``workers`` and ``chunk`` unless ``$TIMID_SCHEDULER`` is set).
    """
    root = str(paths.data_root(root))
    _clear_stale(name, root, key, force)
    base = paths.dataset_dir(name, root)
    check_writable(base)
    calls = [(job, config, name, root, key) for job in jobs]
    with chosen(executor, lambda: local_executor(workers, chunk)) as executor, \
            tqdm(total=len(jobs), desc=f"dataset {name}", unit="episode", disable=not progress) as bar:
        records = _run_all(run_episode, calls, executor, bar)
    order = {job.id: i for i, job in enumerate(jobs)}
    records.sort(key=lambda ep: order[ep.id])
    files = {}
    for ep in records:
        for file in [paths.labels_path(name, ep.id, root), paths.trace_path(name, ep.id, root)] + [
                paths.video_path(name, ep.id, view, root) for view in ep.views]:
            files[file.relative_to(base).as_posix()] = sha256_file(file)
    manifest = Manifest(name=name, episodes=records, files=files, seed=seed, code_version=code_version,
                        config=manifest_config)
    save_manifest(manifest, root)
    return manifest
