"""Where a job's runner executes: the :class:`Executor` protocol and two local implementations.

The worker (:mod:`engine.jobs.worker`) owns the queue side -- picking, heartbeats, finishing --
and hands the runner to an executor as a :class:`Task`. The runner writes its own progress to
the store (through a :class:`~engine.jobs.context.JobContext` built where it runs), so an
executor only has to run ``execute(task)`` somewhere and return its value in a
:class:`~concurrent.futures.Future`:

* :class:`InlineExecutor` (``"inline"``): in the worker process, on a daemon thread (the
  worker's main thread stays free to supervise and handle signals). Fast start, shares the
  worker's imports; a runner that holds the GIL for long stretches delays heartbeats.
* :class:`LocalProcessExecutor` (``"process"``): in one warm ``spawn``-ed child process
  (``concurrent.futures.ProcessPoolExecutor``), so solvers never share the worker's GIL and a
  crashing extension cannot take the worker down (the job fails with ``BrokenProcessPool``
  and the next job gets a fresh child); the child exits when the worker dies. The runner
  must be importable by name (a module-level function), and a script that runs a worker must
  guard it with ``if __name__ == "__main__":`` (``cell worker`` does).

A later executor (a process pool, Ray) implements the same three methods.
"""

from __future__ import annotations

import multiprocessing
import os
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any, Literal, Protocol

from engine.errors import BadInput
from engine.store import Database

from .context import DEFAULT_MIN_INTERVAL, JobContext, run_with_context
from .model import Claim
from .queue import JobQueue

ExecutorName = Literal["inline", "process"]
#: Names accepted by :func:`make_executor`.
EXECUTORS: tuple[ExecutorName, ...] = ("inline", "process")


@dataclass(frozen=True)
class Task:
    """One attempt of one job, as handed to an executor (picklable).

    Attributes
    ----------
    store_root : str
        Folder of the store database.
    claim : Claim
        The attempt (job id, attempt number = fencing token, lease, parameters).
    runner : callable
        ``runner(ctx) -> JSON value``; module-level for process executors.
    min_interval : float
        Smallest time between two progress writes (s).
    lock_timeout : float
        Store lock timeout (s) where the runner executes.
    """

    store_root: str
    claim: Claim
    runner: Callable[[JobContext], Any]
    min_interval: float = DEFAULT_MIN_INTERVAL
    lock_timeout: float = 10.0


def execute(task: Task, interrupt: threading.Event | None = None) -> Any:
    """Run a task where this function is called; returns the runner's value."""
    queue = JobQueue(Database(task.store_root, lock_timeout=task.lock_timeout))
    ctx = JobContext(queue, task.claim, min_interval=task.min_interval, interrupt=interrupt)
    return run_with_context(task.runner, ctx)


class Executor(Protocol):
    """Runs tasks; see the module docstring."""

    name: str

    def submit(self, task: Task) -> Future[Any]:
        """Start the task; the future holds the runner's value or exception."""
        ...

    def interrupt(self) -> None:
        """Ask running tasks to stop soon (cooperative; the queue's fencing stops the rest)."""
        ...

    def shutdown(self) -> None:
        """Release resources; does not wait for running tasks."""
        ...


class InlineExecutor:
    """Runs each task in this process on a daemon thread (see the module docstring)."""

    name = "inline"

    def __init__(self) -> None:
        self._interrupt = threading.Event()

    def submit(self, task: Task) -> Future[Any]:
        self._interrupt = threading.Event()
        future: Future[Any] = Future()
        interrupt = self._interrupt

        def target() -> None:
            if not future.set_running_or_notify_cancel():
                return
            try:
                future.set_result(execute(task, interrupt))
            except BaseException as exc:  # handed to the worker through the future
                future.set_exception(exc)

        threading.Thread(target=target, name=f"job-{task.claim.job_id}", daemon=True).start()
        return future

    def interrupt(self) -> None:
        self._interrupt.set()

    def shutdown(self) -> None:
        self._interrupt.set()


def exit_with_parent(parent_pid: int, period: float = 0.5) -> None:
    """In a pool child: exit as soon as the worker that spawned it is gone (killed outright).

    Otherwise an orphan child would keep running its job -- and renewing the lease with its
    progress writes -- for a worker that can no longer store the result.
    """

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(period)
        os._exit(0)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


class LocalProcessExecutor:
    """Runs tasks in one warm spawned child process (see the module docstring)."""

    name = "process"

    def __init__(self) -> None:
        self._pool: ProcessPoolExecutor | None = None

    def submit(self, task: Task) -> Future[Any]:
        if self._pool is None:
            self._pool = ProcessPoolExecutor(max_workers=1,
                                             mp_context=multiprocessing.get_context("spawn"),
                                             initializer=exit_with_parent,
                                             initargs=(os.getpid(),))
        pool = self._pool
        future = pool.submit(execute, task)

        def forget_broken(done: Future[Any]) -> None:
            if isinstance(done.exception(), BrokenProcessPool) and self._pool is pool:
                self._pool = None  # the child died: the next task gets a fresh one

        future.add_done_callback(forget_broken)
        return future

    def interrupt(self) -> None:
        """Nothing to signal in the child: the worker releases the lease first, and the
        child's next progress write raises :class:`~engine.jobs.errors.LeaseLost`."""

    def shutdown(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None


def make_executor(name: str) -> Executor:
    """The executor called ``name`` (``"inline"`` or ``"process"``)."""
    if name == "inline":
        return InlineExecutor()
    if name == "process":
        return LocalProcessExecutor()
    raise BadInput(f"Expected an executor from {list(EXECUTORS)}, got {name!r}")
