"""Background jobs: a queue in the store, a worker process and pluggable executors.

* :mod:`engine.jobs.queue` -- :class:`JobQueue`: submit, list, show, cancel, result; the
  worker side (pick with a lease, heartbeat, progress, finish exactly once, release) fenced by
  the attempt number;
* :mod:`engine.jobs.leases` -- the lease, claim and fencing transitions behind the queue's
  worker side (pick, reap expired leases, renew, finish, release);
* :mod:`engine.jobs.records` -- the store layout of jobs and the record helpers (documents,
  events, bounded progress history, ids);
* :mod:`engine.jobs.context` -- :class:`JobContext`: what a runner sees (parameters, throttled
  progress, cancel and stop flags);
* :mod:`engine.jobs.executor` -- :class:`Executor` and the local implementations
  (``inline``, ``process``);
* :mod:`engine.jobs.worker` -- :class:`Worker` and :class:`JobKind` (the registry entries the
  composition root provides, e.g. ``"layout"``);
* :mod:`engine.jobs.text` -- how job figures read (significant digits);
* :mod:`engine.jobs.workers` -- which workers are alive (their heartbeats), stop requests,
  and starting a detached ``cell worker`` (:func:`launch_worker`).

Example (the console's composition root registers the kinds)::

    db = Database(open_workspace().store_dir)
    job = JobQueue(db).submit("layout", {"problem": {...}}, label="cell-a.yaml")
    Worker(db, {"layout": JobKind("layout", run_layout)}).run()   # in `cell worker`
    JobQueue(db).get(job.id).state                                # "succeeded"
"""

from __future__ import annotations

from .context import JobContext
from .errors import JobCancelled, JobInterrupted, LeaseLost
from .executor import (
    EXECUTORS,
    Executor,
    InlineExecutor,
    LocalProcessExecutor,
    Task,
    execute,
    make_executor,
)
from .model import STATES, TERMINAL, Claim, Job, JobState, Outcome, progress_record
from .queue import DEFAULT_LEASE, MAX_PROGRESS, JobQueue
from .text import figure, progress_text, summary_text
from .worker import JobKind, Worker, worker_id
from .workers import (
    NO_WORKER,
    WorkerLaunch,
    WorkerStatus,
    alive_workers,
    launch_worker,
    list_workers,
    recent_launches,
    request_stop,
    worker_line,
)

__all__ = ["DEFAULT_LEASE", "EXECUTORS", "MAX_PROGRESS", "NO_WORKER", "STATES", "TERMINAL",
           "Claim", "Executor", "InlineExecutor", "Job", "JobCancelled", "JobContext",
           "JobInterrupted", "JobKind", "JobQueue", "JobState", "LeaseLost",
           "LocalProcessExecutor", "Outcome", "Task", "Worker", "WorkerLaunch", "WorkerStatus",
           "alive_workers", "execute", "figure", "launch_worker", "list_workers",
           "make_executor", "progress_record", "progress_text", "recent_launches",
           "request_stop", "summary_text", "worker_id", "worker_line"]
