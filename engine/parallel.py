"""Parallel task maps beside the job executor: :class:`TaskPool`, :class:`LocalPool`, Ray.

A job runner that has many independent pieces of work (layout starts, layout problems, the
placements of a simulation search, thesis 3.2.2) hands them to a pool with
``pool.map(fn, items, on_result=..., cancel=...)`` and gets one :class:`Result` per item, in
item order, whichever pool ran them:

* :class:`LocalPool` (default): ``concurrent.futures.ProcessPoolExecutor`` with ``spawn``
  (one PyBullet client per process, no forked solver state). A worker process that dies in
  the middle of a task (segfault, OOM kill) breaks the pool; the pool is rebuilt and every
  unfinished task is submitted again, up to ``max_retries`` extra attempts each.
* :class:`engine.parallel_ray.RayPool` (optional extra ``adaptive-cell[cluster]``): Ray
  tasks ``num_cpus=1, max_retries=3, retry_exceptions=False`` on ``ray.init(address=...)``;
  ``"local"`` starts a local Ray with 2 CPUs. Ray is imported there only.

An exception raised by ``fn`` is a result (``ok=False``, ``error`` its text), never retried:
a deterministic failure would fail again. Warm state -- a simulation or robot model a task
needs every time -- lives in a per-process cache, :func:`warm`, so each worker process builds
it once and reuses it for its later tasks (Ray reuses its worker processes the same way).

``fn`` must be importable by name (a module-level function) and ``items`` picklable.
"""

from __future__ import annotations

import multiprocessing
import os
import threading
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Protocol

from engine.errors import BadInput

__all__ = ["CANCELLED", "LocalPool", "Result", "TaskPool", "make_pool", "warm"]

#: ``Result.error`` of a task that was not run because the map was cancelled.
CANCELLED = "cancelled"
#: Default number of extra attempts of a task whose worker died.
MAX_RETRIES = 3

_WARM: dict[str, Any] = {}


def warm(key: str, build: Callable[[], Any]) -> Any:
    """The per-process cached value ``key``, built with ``build()`` the first time."""
    if key not in _WARM:
        _WARM[key] = build()
    return _WARM[key]


@dataclass(frozen=True)
class Result:
    """Outcome of one task of a map.

    Attributes
    ----------
    index : int
        Position of the item in ``items``.
    ok : bool
        Whether ``fn`` returned.
    value : Any
        What ``fn`` returned (None when not ok).
    error : str
        Why not ok: ``"Type: message"`` of the exception, ``"worker died"`` after the last
        retry, or :data:`CANCELLED`.
    attempts : int
        Attempts made (1 + retries after worker deaths).
    """

    index: int
    ok: bool
    value: Any = None
    error: str = ""
    attempts: int = 1

    def to_dict(self) -> dict[str, Any]:
        return {"index": self.index, "ok": self.ok, "value": self.value, "error": self.error,
                "attempts": self.attempts}


OnResult = Callable[[Result], None]


class TaskPool(Protocol):
    """Runs ``fn(item)`` for every item somewhere; see the module docstring."""

    name: str
    n_workers: int

    def map(self, fn: Callable[[Any], Any], items: Iterable[Any], *,
            on_result: OnResult | None = None,
            cancel: threading.Event | None = None) -> list[Result]:
        """One :class:`Result` per item, in item order; ``on_result`` is called (in the
        caller's thread) as each finishes; once ``cancel`` is set, tasks not yet finished
        are dropped and reported as :data:`CANCELLED`."""
        ...

    def close(self) -> None:
        """Release the workers (idempotent)."""
        ...


def call_task(fn: Callable[[Any], Any], item: Any) -> tuple[bool, Any]:
    """Run one task where called: ``(True, value)`` or ``(False, "Type: message")``."""
    try:
        return True, fn(item)
    except Exception as exc:  # a task's failure is a result, not a crash of the map
        return False, f"{type(exc).__name__}: {exc}"


#: Environment variables that size the BLAS/OpenMP thread pools of a worker process.
THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def _exit_with_parent(parent_pid: int, initializer: Callable[[], None] | None,
                      threads: int | None = 1) -> None:
    if threads is not None:  # before numpy loads here: n workers must not oversubscribe n cores
        for var in THREAD_VARS:
            os.environ[var] = str(threads)
    from engine.jobs.executor import exit_with_parent

    exit_with_parent(parent_pid)
    if initializer is not None:
        initializer()


@contextmanager
def _environment(values: dict[str, str]) -> Iterator[None]:
    """Set environment variables for processes started inside the block, then restore."""
    old = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


class LocalPool:
    """``n_workers`` spawned processes on this machine (see the module docstring).

    Parameters
    ----------
    n_workers : int
        Processes (default: CPUs of this machine).
    initializer : callable, optional
        Module-level function run once in each new process (pre-load warm state).
    max_retries : int
        Extra attempts of a task whose worker process died.
    threads : int or None
        BLAS/OpenMP threads per worker process (:data:`THREAD_VARS`, set before numpy loads
        there; default 1 so that ``n_workers`` processes use ``n_workers`` cores); None: leave.
    """

    name = "local"

    def __init__(self, n_workers: int | None = None, *,
                 initializer: Callable[[], None] | None = None,
                 max_retries: int = MAX_RETRIES, threads: int | None = 1) -> None:
        n = (os.cpu_count() or 1) if n_workers is None else int(n_workers)
        if n < 1:
            raise BadInput(f"Expected at least 1 worker, got {n_workers}")
        self.n_workers = n
        self.initializer = initializer
        self.max_retries = int(max_retries)
        self.threads = threads
        self._pool: ProcessPoolExecutor | None = None

    def _executor(self) -> ProcessPoolExecutor:
        if self._pool is None:
            self._pool = ProcessPoolExecutor(
                max_workers=self.n_workers, mp_context=multiprocessing.get_context("spawn"),
                initializer=_exit_with_parent,
                initargs=(os.getpid(), self.initializer, self.threads))
        return self._pool

    def _child_env(self) -> dict[str, str]:
        return {} if self.threads is None else dict.fromkeys(THREAD_VARS, str(self.threads))

    def _forget(self, pool: ProcessPoolExecutor) -> None:
        """A broken pool: shut it down; the next submit makes a fresh one."""
        pool.shutdown(wait=False, cancel_futures=True)
        if self._pool is pool:
            self._pool = None

    def _drop_pool(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None

    def map(self, fn: Callable[[Any], Any], items: Iterable[Any], *,
            on_result: OnResult | None = None,
            cancel: threading.Event | None = None) -> list[Result]:
        todo: Sequence[Any] = list(items)
        results: dict[int, Result] = {}
        attempts = dict.fromkeys(range(len(todo)), 0)
        # future -> (item index, the pool it was submitted to)
        pending: dict[Future[tuple[bool, Any]], tuple[int, ProcessPoolExecutor]] = {}

        def finish(res: Result) -> None:
            results[res.index] = res
            if on_result is not None:
                on_result(res)

        def submit(i: int) -> None:
            attempts[i] += 1
            with _environment(self._child_env()):  # a new process may start in submit
                for _ in range(2):
                    pool = self._executor()
                    try:
                        pending[pool.submit(call_task, fn, todo[i])] = (i, pool)
                        return
                    except BrokenProcessPool:  # broke since the last wait: a fresh one
                        self._forget(pool)
            raise BrokenProcessPool("worker processes die at start-up")

        for i in range(len(todo)):
            submit(i)
        while pending:
            if cancel is not None and cancel.is_set():
                break
            done, _ = wait(list(pending), timeout=0.1, return_when=FIRST_COMPLETED)
            for fut in done:
                i, pool = pending.pop(fut)
                try:
                    ok, value = fut.result()
                except BrokenProcessPool:  # a worker died: its pool's unfinished tasks rerun
                    self._forget(pool)
                    if attempts[i] > self.max_retries:
                        finish(Result(i, False, None, "worker died", attempts[i]))
                    else:
                        submit(i)
                    continue
                finish(Result(i, ok, value if ok else None, "" if ok else value, attempts[i]))
        if pending:  # cancelled
            for fut in pending:
                fut.cancel()
            self._drop_pool()
            for i in sorted(i for i, _ in pending.values()):
                finish(Result(i, False, None, CANCELLED, attempts[i]))
        return [results[i] for i in range(len(todo))]

    def close(self) -> None:
        self._drop_pool()

    def __enter__(self) -> LocalPool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def make_pool(cluster: str | None = None, n_workers: int | None = None, *,
              initializer: Callable[[], None] | None = None) -> TaskPool:
    """The pool a configuration names: no ``cluster`` -> :class:`LocalPool`; ``cluster``
    ``"local"`` or a Ray address (``"auto"``, ``"ray://host:10001"``, ``"host:6379"``) ->
    :class:`engine.parallel_ray.RayPool` (needs ``adaptive-cell[cluster]``)."""
    if not cluster:
        return LocalPool(n_workers, initializer=initializer)
    from engine.parallel_ray import RayPool

    return RayPool(cluster, n_workers=n_workers, initializer=initializer)
