"""What a job runner sees: its parameters, throttled progress writes and the stop flags.

A runner is a callable ``run(ctx: JobContext) -> dict`` (registered per job kind, see
:class:`~engine.jobs.worker.JobKind`). It calls :meth:`JobContext.report` as it works; writes
reach the store at most every ``min_interval`` seconds (default 0.2 s, i.e. <= 5 writes/s; the
latest record in between is kept and written by the next due call or :meth:`JobContext.flush`).
Each write also renews the lease and reads the job's cancel flag, so :meth:`report` raises
:class:`~engine.jobs.errors.JobCancelled` once the operator cancelled,
:class:`~engine.jobs.errors.LeaseLost` once the attempt was fenced off, and
:class:`~engine.jobs.errors.JobInterrupted` once the worker is shutting down. Code that cannot
raise (a solver's C callback) polls :meth:`should_stop` instead and raises later with
:meth:`check`.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

from .errors import JobCancelled, JobInterrupted, LeaseLost
from .model import Claim, progress_record
from .queue import JobQueue

#: Default smallest time between two progress writes (s).
DEFAULT_MIN_INTERVAL = 0.2


class JobContext:
    """Progress and stop flags of one attempt of one job.

    Parameters
    ----------
    queue : JobQueue
    claim : Claim
    min_interval : float
        Smallest time between two progress writes (s).
    interrupt : threading.Event, optional
        Set by the worker when it shuts down (in-process executors).
    """

    def __init__(self, queue: JobQueue, claim: Claim, *,
                 min_interval: float = DEFAULT_MIN_INTERVAL,
                 interrupt: threading.Event | None = None) -> None:
        self.queue = queue
        self.claim = claim
        self.min_interval = float(min_interval)
        self._interrupt = interrupt or threading.Event()
        self._lock = threading.Lock()
        self._pending: dict[str, Any] | None = None
        self._last_write = -float("inf")
        self._cancelled = False
        self._lost: LeaseLost | None = None
        self.writes = 0

    @property
    def params(self) -> dict[str, Any]:
        """Parameters the job was submitted with."""
        return self.claim.params

    @property
    def job_id(self) -> str:
        """Id of the job."""
        return self.claim.job_id

    def report(self, *, iteration: int | None = None, objective: float | None = None,
               violation: float | None = None, message: str | None = None,
               fraction: float | None = None, check: bool = True) -> None:
        """Record progress (throttled) and, with ``check``, raise if the runner must stop.

        Fields left None keep the value of a pending (not yet written) record, so a message
        followed at once by an iteration is written as one record. Pass ``check=False`` from
        callbacks that must not raise (a solver's C callback) and poll :meth:`should_stop`.
        """
        new = progress_record(self.queue.clock(), iteration=iteration, objective=objective,
                              violation=violation, message=message, fraction=fraction)
        with self._lock:
            if self._pending is not None:
                new = {k: (self._pending[k] if v is None else v) for k, v in new.items()}
            self._pending = new
            if new["t"] - self._last_write >= self.min_interval:
                self._write_locked()
        if check:
            self.check()

    def flush(self) -> None:
        """Write the pending record now (if any)."""
        with self._lock:
            if self._pending is not None:
                self._write_locked()

    def note_cancel(self, requested: bool) -> None:
        """Remember a cancel flag read elsewhere (the worker's heartbeat)."""
        if requested:
            self._cancelled = True

    def note_lost(self, exc: LeaseLost) -> None:
        """Remember that the attempt was fenced off (seen by the worker's heartbeat)."""
        self._lost = exc

    def should_stop(self) -> bool:
        """Whether the runner must stop (cancelled, fenced off or interrupted); never raises."""
        return self._cancelled or self._lost is not None or self._interrupt.is_set()

    def check(self) -> None:
        """Raise the reason to stop, if any (see the module docstring)."""
        if self._lost is not None:
            raise self._lost
        if self._interrupt.is_set():
            raise JobInterrupted(f"job {self.job_id}: the worker is shutting down")
        if self._cancelled:
            raise JobCancelled(f"job {self.job_id} was cancelled")

    def _write_locked(self) -> None:
        record, self._pending = self._pending, None
        if record is None:
            return
        self._last_write = record["t"]
        try:
            self.note_cancel(self.queue.report(self.claim, record))
            self.writes += 1
        except LeaseLost as exc:
            self._lost = exc


def run_with_context(runner: Callable[[JobContext], Any], ctx: JobContext) -> Any:
    """Run ``runner(ctx)``, flush its last progress record, and return its result."""
    try:
        return runner(ctx)
    finally:
        ctx.flush()
