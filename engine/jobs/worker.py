"""The worker loop: pick jobs from the queue, run them on an executor, heartbeat, finish once.

``cell worker`` runs one :class:`Worker` as a long-lived process of its own (a systemd unit, a
tmux window), never as a child of a console, so jobs survive the operator's SSH session.

Loop: every ``poll_interval`` seconds a lock-free look at the index
(:meth:`~engine.jobs.queue.JobQueue.has_work`); when something is queued (or a lease expired) the
worker picks the oldest job of a kind in its registry, hands the runner to the executor and,
while it runs, renews the lease from a heartbeat thread every ``heartbeat_interval`` seconds
(default a third of the lease). The runner's value is stored with
:meth:`~engine.jobs.queue.JobQueue.finish`, fenced by the attempt number; a runner exception
fails the job (message and traceback in the log), :class:`~engine.jobs.errors.JobCancelled`
cancels it, :class:`~engine.jobs.errors.LeaseLost` abandons the attempt (another attempt owns
the job now).

While it runs, the worker writes a heartbeat of its own (:mod:`engine.jobs.workers`) so that
every front end can tell whether a worker is alive, and stops when that document says
``stop_requested``.

Shutdown (:meth:`Worker.stop`, a stop request in the store, SIGTERM or SIGINT after
:meth:`Worker.install_signal_handlers`):
no new job is picked; the running job gets ``grace`` seconds to finish; after that its lease is
released (the job is queued again for the next worker, or cancelled if a cancel was requested)
and the runner is interrupted. A worker killed outright (SIGKILL, power loss) stops
heartbeating; its job is re-queued once the lease expires.
"""

from __future__ import annotations

import logging
import os
import secrets
import signal
import socket
import threading
import time
import traceback
from collections.abc import Callable, Mapping
from concurrent.futures import Future
from concurrent.futures import wait as wait_futures
from dataclasses import dataclass
from types import FrameType
from typing import Any

from engine.errors import BadInput, EngineError
from engine.store import Database

from .errors import JobCancelled, JobInterrupted, LeaseLost
from .executor import Executor, InlineExecutor, Task
from .model import Claim, Outcome
from .queue import DEFAULT_LEASE, JobQueue
from .workers import BEAT_INTERVAL, Heartbeat

log = logging.getLogger("engine.jobs.worker")


@dataclass(frozen=True)
class JobKind:
    """A kind of job a worker can run.

    Attributes
    ----------
    name : str
        Kind name stored in the job (``"layout"``).
    run : callable
        ``run(ctx: JobContext) -> JSON value`` (module-level for process executors).
    summarise : callable, optional
        ``summarise(result) -> dict``: a few fields for listings (status, objective).
    description : str
        One line for help texts.
    """

    name: str
    run: Callable[..., Any]
    summarise: Callable[[Any], dict[str, Any]] | None = None
    description: str = ""


def worker_id() -> str:
    """``host:pid:<4 hex>``, the lease owner name of this process."""
    return f"{socket.gethostname()}:{os.getpid()}:{secrets.token_hex(2)}"


class Worker:
    """Runs queued jobs (see the module docstring).

    Parameters
    ----------
    db : Database
        The workspace's store.
    registry : mapping of str to JobKind
        Kinds this worker runs; jobs of other kinds are left for other workers.
    executor : Executor, optional
        Where runners execute (default :class:`~engine.jobs.executor.InlineExecutor`).
    poll_interval : float
        Seconds between two looks at the queue (pick-up latency is about this).
    lease : float
        Lease of a picked job (s); a worker silent for this long is presumed dead.
    heartbeat_interval : float, optional
        Seconds between lease renewals (default ``lease / 3``).
    grace : float
        Seconds a running job gets to finish after a stop request before it is released.
    min_interval : float
        Smallest time between two progress writes of a runner (s).
    owner : str, optional
        Lease owner name (default :func:`worker_id`).
    beat_interval : float
        Seconds between two heartbeats of the worker (:mod:`engine.jobs.workers`: who shows
        the queue says whether a worker is alive).
    """

    def __init__(self, db: Database, registry: Mapping[str, JobKind],
                 executor: Executor | None = None, poll_interval: float = 0.25, *,
                 lease: float = DEFAULT_LEASE, heartbeat_interval: float | None = None,
                 grace: float = 10.0, min_interval: float = 0.2,
                 owner: str | None = None, beat_interval: float = BEAT_INTERVAL) -> None:
        for name, value in (("poll_interval", poll_interval), ("lease", lease),
                            ("grace", grace + 1.0), ("min_interval", min_interval + 1.0)):
            if not value > 0.0:
                raise BadInput(f"Expected {name} > 0 s, got {value!r}")
        if not registry:
            raise BadInput("Expected at least one job kind in the worker's registry")
        self.db = db
        self.queue = JobQueue(db)
        self.registry = dict(registry)
        self.executor: Executor = executor or InlineExecutor()
        self.poll_interval = float(poll_interval)
        self.lease = float(lease)
        self.heartbeat_interval = float(heartbeat_interval or lease / 3.0)
        if not 0.0 < self.heartbeat_interval < self.lease:
            raise BadInput(f"Expected 0 < heartbeat_interval < lease ({self.lease:g} s), got "
                           f"{self.heartbeat_interval!r}")
        self.grace = float(grace)
        self.min_interval = float(min_interval)
        self.owner = owner or worker_id()
        self._stop = threading.Event()
        self.jobs_run = 0
        self.presence = Heartbeat(db, self.owner, sorted(self.registry), self.stop,
                                   beat_interval)

    # -- control ---------------------------------------------------------------------------
    def stop(self) -> None:
        """Ask the worker to stop gracefully (safe from signal handlers and other threads)."""
        self._stop.set()

    @property
    def stopping(self) -> bool:
        """Whether a stop was requested."""
        return self._stop.is_set()

    def install_signal_handlers(self) -> None:
        """SIGTERM and SIGINT request a graceful stop (call from the main thread)."""

        def handler(signum: int, _frame: FrameType | None) -> None:
            log.info("signal %s: stopping after the current job (grace %.0f s)",
                     signal.Signals(signum).name, self.grace)
            self.stop()

        signal.signal(signal.SIGTERM, handler)
        signal.signal(signal.SIGINT, handler)

    # -- loop ------------------------------------------------------------------------------
    def run(self, *, once: bool = False) -> int:
        """Work until stopped; with ``once``, until no job can be picked. Returns jobs run."""
        log.info("worker %s: kinds %s, executor %s, poll %.2f s, lease %.1f s", self.owner,
                 sorted(self.registry), self.executor.name, self.poll_interval, self.lease)
        self.presence.start()
        try:
            while not self.stopping:
                try:
                    ran = self.run_one()
                except (EngineError, OSError) as exc:  # store busy, damaged or disk full:
                    log.error("store: %s", exc)     # keep the worker alive and retry
                    ran = False
                if not ran:
                    if once:
                        break
                    self._stop.wait(self.poll_interval)
        finally:
            self.presence.stop()
            self.executor.shutdown()
        log.info("worker %s: stopped after %d job(s)", self.owner, self.jobs_run)
        return self.jobs_run

    def run_one(self) -> bool:
        """Pick and run one job; False when none could be picked."""
        kinds = list(self.registry)
        if not self.queue.has_work(kinds):
            return False
        claim = self.queue.pick(self.owner, kinds=kinds, lease=self.lease)
        if claim is None:
            return False
        self.jobs_run += 1
        self.presence.job = claim.job_id
        try:
            self._run_claim(claim)
        finally:
            self.presence.job = None
        return True

    def _run_claim(self, claim: Claim) -> None:
        kind = self.registry[claim.kind]
        log.info("job %s (%s) attempt %d: started", claim.job_id, claim.kind, claim.attempt)
        t0 = time.monotonic()
        task = Task(str(self.db.root), claim, kind.run, self.min_interval, self.db.lock_timeout)
        future = self.executor.submit(task)
        lost = threading.Event()
        beat_stop = threading.Event()
        beat = threading.Thread(target=self._heartbeat, args=(claim, lost, beat_stop),
                                name=f"heartbeat-{claim.job_id}", daemon=True)
        beat.start()
        released = False
        deadline: float | None = None
        try:
            while not wait_futures([future], timeout=0.1).done:
                if lost.is_set():
                    self.executor.interrupt()
                if self.stopping and deadline is None:
                    deadline = time.monotonic() + self.grace
                if deadline is not None and time.monotonic() >= deadline and not released:
                    released = self._release(claim)
                    self.executor.interrupt()
                    wait_futures([future], timeout=2.0)
                    break
        finally:
            beat_stop.set()
            beat.join()
        if released or lost.is_set() or not future.done():
            log.info("job %s attempt %d: left to the queue (%s)", claim.job_id, claim.attempt,
                     "released" if released else "lease lost")
            return
        self._complete(claim, kind, future, time.monotonic() - t0)

    def _complete(self, claim: Claim, kind: JobKind, future: Future[Any],
                  seconds: float) -> None:
        exc = future.exception()
        outcome: Outcome
        result: Any = None
        error: str | None = None
        summary: dict[str, Any] | None = None
        if exc is None:
            outcome, result = "succeeded", future.result()
            if kind.summarise is not None:
                try:
                    summary = kind.summarise(result)
                except (KeyError, TypeError, ValueError) as exc:
                    log.error("job %s: summary failed (result kept): %r", claim.job_id, exc)
        elif isinstance(exc, LeaseLost):
            log.warning("job %s attempt %d: abandoned: %s", claim.job_id, claim.attempt, exc)
            return
        elif isinstance(exc, JobInterrupted):
            self._release(claim)
            return
        elif isinstance(exc, JobCancelled):
            outcome, error = "cancelled", "cancelled by the operator"
        else:
            outcome, error = "failed", f"{type(exc).__name__}: {exc}"
            log.error("job %s attempt %d failed:\n%s", claim.job_id, claim.attempt,
                      "".join(traceback.format_exception(exc)).rstrip())
        try:
            self.queue.finish(claim, outcome, result=result, error=error, summary=summary)
        except LeaseLost as lost:
            log.warning("job %s attempt %d: result discarded: %s", claim.job_id,
                        claim.attempt, lost)
            return
        log.info("job %s attempt %d: %s in %.2f s", claim.job_id, claim.attempt, outcome,
                 seconds)

    def _release(self, claim: Claim) -> bool:
        try:
            self.queue.release(claim, "worker stopped")
        except LeaseLost:
            return False
        log.info("job %s attempt %d: released to the queue", claim.job_id, claim.attempt)
        return True

    def _heartbeat(self, claim: Claim, lost: threading.Event, stop: threading.Event) -> None:
        while not stop.wait(self.heartbeat_interval):
            try:
                cancel = self.queue.heartbeat(claim)
            except LeaseLost as exc:
                log.warning("job %s attempt %d: %s", claim.job_id, claim.attempt, exc)
                lost.set()
                return
            except EngineError as exc:
                log.warning("job %s heartbeat failed (will retry): %s", claim.job_id, exc)
                continue
            if cancel:
                log.info("job %s: cancel requested", claim.job_id)
