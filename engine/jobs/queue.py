"""The job queue in the store: submit, pick with a lease, heartbeat, progress, finish, cancel.

Jobs live in the workspace's :class:`~engine.store.Database` (the same folder and lock as the
skill store), so every console, CLI call and worker process sees the same queue:

* ``jobs/index`` (keyed table ``jobs``): one small document per job (:mod:`engine.jobs.model`);
* ``jobs/<id>``: integer-id tables ``progress`` (the records, at most :data:`MAX_PROGRESS`,
  oldest dropped) and ``events`` (submitted, picked, requeued, released, finished, ...);
* blobs ``job_params/`` and ``job_results/``: parameters and results (content-addressed JSON).

Life cycle: ``queued`` -> (:meth:`JobQueue.pick`) ``running`` -> ``succeeded`` | ``failed`` |
``cancelled``. A pick increments ``attempt`` (the fencing token) and sets a lease
(``lease_expires = now + lease``) that the worker renews with :meth:`JobQueue.heartbeat` (and
every progress write). A running job whose lease expired is re-queued by the next pick
(:meth:`JobQueue.requeue_expired`) -- or failed after ``max_attempts`` lost attempts, or
cancelled when a cancel was requested -- and picked again with a new attempt number. Every write
of an attempt (heartbeat, progress, finish) checks, under the store lock, that the job is still
running *that* attempt and otherwise raises :class:`~engine.jobs.errors.LeaseLost`: a zombie
worker (paused, partitioned, killed after the lease expired) can never overwrite a newer
attempt, and a job finishes exactly once (a finished job is terminal).

Cancelling a queued job ends it at once; cancelling a running one sets ``cancel_requested``,
which the runner sees through its progress calls and stops (:class:`~engine.jobs.context.
JobContext`).

Layout: this module is the public API (validation, one store transaction per call); the lease,
claim and fencing transitions are in :mod:`engine.jobs.leases`; the store layout and the
record helpers (documents, events, progress history, ids) in :mod:`engine.jobs.records`.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Mapping
from typing import Any, cast

from engine.errors import BadInput, NotFound
from engine.store import Database, get_doc, new_doc, remove_doc

from . import leases, records
from .model import STATES, TERMINAL, Claim, Job, Outcome
from .records import (
    INDEX_FILE,
    INDEX_TABLE,
    PARAMS_FOLDER,
    RESULTS_FOLDER,
    default_user,
    new_job_id,
)

__all__ = ["DEFAULT_LEASE", "INDEX_FILE", "INDEX_TABLE", "MAX_PROGRESS", "PARAMS_FOLDER",
           "RESULTS_FOLDER", "JobQueue", "default_user", "new_job_id"]

#: Largest number of progress records kept per job (the oldest are dropped).
MAX_PROGRESS = 1000
#: Default lease (s): a worker silent for this long is presumed dead.
DEFAULT_LEASE = 15.0


class JobQueue:
    """Jobs of one store database (see the module docstring).

    Parameters
    ----------
    db : Database
        The workspace's store (``Database(workspace.store_dir)``).
    clock : callable, optional
        Current time in POSIX seconds (default :func:`time.time`); tests pass a manual clock's
        ``now``.
    """

    def __init__(self, db: Database, *, clock: Callable[[], float] | None = None) -> None:
        self.db = db
        self.clock = clock or time.time

    # -- submitting and reading ------------------------------------------------------------
    def submit(self, kind: str, params: Mapping[str, Any], *, label: str = "",
               submitted_by: str | None = None, max_attempts: int = 3) -> Job:
        """Queue a job of ``kind`` with JSON ``params``; returns it (state ``queued``).

        ``max_attempts`` bounds the attempts lost to dead workers (expired leases) before the
        job fails; graceful releases do not count.
        """
        if not kind or not isinstance(kind, str):
            raise BadInput(f"Expected a job kind name, got {kind!r}")
        if int(max_attempts) < 1:
            raise BadInput(f"Expected max_attempts >= 1, got {max_attempts!r}")
        now = self.clock()
        with self.db.transaction() as tx:
            try:
                ref = tx.write_blob(PARAMS_FOLDER, dict(params))
            except (TypeError, ValueError) as exc:
                raise BadInput(f"job parameters must be plain JSON (no NaN): {exc}") from None
            jobs = records.index(tx)
            job_id = new_job_id(now)
            while get_doc(jobs, job_id) is not None:
                job_id = new_job_id(now)
            doc = records.new_job_doc(job_id, kind, label=label, now=now,
                                      submitted_by=submitted_by or default_user(),
                                      params_ref=ref, max_attempts=int(max_attempts))
            # the event first, the index last: a reader that sees the job sees its event
            records.add_event(tx, job_id, now, "submitted", by=doc["submitted_by"])
            jobs.insert(new_doc(doc, job_id))
        return Job.from_doc(doc)

    def list_jobs(self, states: Iterable[str] | None = None) -> list[Job]:
        """Every job (oldest first), optionally only those in ``states``."""
        wanted = None if states is None else set(states)
        if wanted is not None and not wanted <= set(STATES):
            raise BadInput(f"Expected job states from {list(STATES)}, got {sorted(wanted)}")
        with self.db.snapshot() as tx:
            docs = [dict(d) for d in records.index(tx).all()]
        jobs = [Job.from_doc(d) for d in docs if wanted is None or d["state"] in wanted]
        return sorted(jobs, key=lambda j: (j.submitted_at, j.id))

    def resolve(self, job_id: str) -> str:
        """The full id of ``job_id`` or of the one job whose id starts with it."""
        with self.db.snapshot() as tx:
            ids = tx.keys(INDEX_FILE, INDEX_TABLE)
        if job_id in ids:
            return job_id
        matches = [i for i in ids if job_id and i.startswith(job_id)]
        if len(matches) == 1:
            return matches[0]
        if not matches:
            raise NotFound(f"no job {job_id!r}; `cell jobs ls` lists the jobs")
        raise BadInput(f"job id {job_id!r} is ambiguous ({len(matches)} jobs start with it); "
                       "give more characters")

    def get(self, job_id: str) -> Job:
        """The job ``job_id`` (a unique prefix is enough)."""
        full = self.resolve(job_id)
        with self.db.snapshot() as tx:
            doc = get_doc(records.index(tx), full)
        if doc is None:
            raise NotFound(f"no job {job_id!r}; `cell jobs ls` lists the jobs")
        return Job.from_doc(dict(doc))

    def params(self, job_id: str) -> dict[str, Any]:
        """Parameters the job was submitted with."""
        full = self.resolve(job_id)
        with self.db.snapshot() as tx:
            doc = records.require(records.index(tx), full)
            return cast(dict[str, Any], tx.read_blob(PARAMS_FOLDER, doc["params"]))

    def result(self, job_id: str) -> dict[str, Any]:
        """Result of a succeeded job.

        Raises
        ------
        NotFound
            When the job has no result (not finished, failed or cancelled).
        """
        full = self.resolve(job_id)
        with self.db.snapshot() as tx:
            doc = records.require(records.index(tx), full)
            if doc.get("result") is None:
                why = f"it is {doc['state']}" + (f": {doc['error']}" if doc.get("error") else "")
                raise NotFound(f"job {full} has no result ({why})")
            return cast(dict[str, Any], tx.read_blob(RESULTS_FOLDER, doc["result"]))

    def progress_history(self, job_id: str) -> list[dict[str, Any]]:
        """Progress records of the job, oldest first (at most :data:`MAX_PROGRESS`)."""
        full = self.resolve(job_id)
        with self.db.snapshot() as tx:
            return records.read_table(tx, full, "progress")

    def events(self, job_id: str) -> list[dict[str, Any]]:
        """Life-cycle events of the job (submitted, picked, requeued, finished, ...)."""
        full = self.resolve(job_id)
        with self.db.snapshot() as tx:
            return records.read_table(tx, full, "events")

    # -- operator actions --------------------------------------------------------------------
    def cancel(self, job_id: str) -> Job:
        """Cancel a queued job now, or ask a running job's runner to stop.

        A finished job is returned unchanged.
        """
        full = self.resolve(job_id)
        now = self.clock()
        with self.db.transaction() as tx:
            jobs = records.index(tx)
            doc = records.require(jobs, full)
            if doc["state"] == "queued":
                doc.update(state="cancelled", finished_at=now, cancel_requested=True,
                           error="cancelled before it started")
                records.add_event(tx, full, now, "cancelled")
            elif doc["state"] == "running" and not doc["cancel_requested"]:
                doc["cancel_requested"] = True
                records.add_event(tx, full, now, "cancel_requested")
            records.put(jobs, doc)
        return Job.from_doc(doc)

    def prune(self, older_than: float) -> list[str]:
        """Delete finished jobs that ended more than ``older_than`` seconds ago (their
        documents, progress and events; result blobs stay, content-addressed). Returns ids."""
        if not older_than >= 0.0:
            raise BadInput(f"Expected an age >= 0 s, got {older_than!r}")
        cutoff = self.clock() - older_than
        with self.db.transaction() as tx:
            jobs = records.index(tx)
            old = [str(d["id"]) for d in jobs.all() if d["state"] in TERMINAL
                   and (d["finished_at"] or 0.0) < cutoff]
            for job_id in old:
                remove_doc(jobs, job_id)
                if tx.file_exists(records.job_file(job_id)):
                    tx.delete_file(records.job_file(job_id))
        return old

    # -- worker side ------------------------------------------------------------------------
    def has_work(self, kinds: Iterable[str] | None = None) -> bool:
        """Cheap lock-free check: is any job queued (or running with an expired lease)?"""
        allowed = None if kinds is None else set(kinds)
        now = self.clock()
        with self.db.snapshot() as tx:
            docs = records.index(tx).all()
        for doc in docs:
            if allowed is not None and doc["kind"] not in allowed:
                continue
            if doc["state"] == "queued" or leases.lease_expired(doc, now):
                return True
        return False

    def requeue_expired(self) -> list[str]:
        """Re-queue (or fail / cancel) every running job whose lease expired; returns their ids."""
        with self.db.transaction() as tx:
            return leases.reap_expired(tx, self.clock())

    def pick(self, owner: str, *, kinds: Iterable[str] | None = None,
             lease: float = DEFAULT_LEASE) -> Claim | None:
        """Claim the oldest queued job of one of ``kinds`` (any kind when None).

        Expired leases are reaped first. Returns None when nothing is queued.
        """
        if not lease > 0.0:
            raise BadInput(f"Expected a lease > 0 s, got {lease!r}")
        allowed = None if kinds is None else set(kinds)
        now = self.clock()
        with self.db.transaction() as tx:
            return leases.claim_oldest(tx, owner, allowed, now, float(lease))

    def heartbeat(self, claim: Claim) -> bool:
        """Renew the claim's lease; returns whether a cancel was requested.

        Raises
        ------
        LeaseLost
            When the job is no longer running this attempt.
        """
        now = self.clock()
        with self.db.transaction() as tx:
            doc = leases.renew_lease(records.index(tx), claim, now)
        return bool(doc["cancel_requested"])

    def report(self, claim: Claim, record: Mapping[str, Any]) -> bool:
        """Store a progress record (see :func:`~engine.jobs.model.progress_record`) and renew
        the lease; returns whether a cancel was requested.

        Raises
        ------
        LeaseLost
            When the job is no longer running this attempt.
        """
        now = self.clock()
        with self.db.transaction() as tx:
            rec = {**record, "attempt": claim.attempt}
            doc = leases.renew_lease(records.index(tx), claim, now, progress=rec)
            records.append_progress(tx, claim.job_id, rec, MAX_PROGRESS)
        return bool(doc["cancel_requested"])

    def finish(self, claim: Claim, outcome: Outcome, *, result: Any = None,
               error: str | None = None, summary: Mapping[str, Any] | None = None) -> Job:
        """End the claim's attempt and the job: exactly once, fenced by the attempt number.

        Parameters
        ----------
        claim : Claim
        outcome : {"succeeded", "failed", "cancelled"}
        result : JSON value, optional
            Stored as a blob (``succeeded`` only).
        error : str, optional
            Why the job failed or was cancelled.
        summary : mapping, optional
            Small JSON summary shown by ``cell jobs ls`` (e.g. status and objective).

        Raises
        ------
        LeaseLost
            When the job is no longer running this attempt (nothing is written).
        """
        if outcome not in TERMINAL:
            raise BadInput(f"Expected an outcome from {sorted(TERMINAL)}, got {outcome!r}")
        now = self.clock()
        with self.db.transaction() as tx:
            doc = leases.finish_claimed(tx, claim, now, outcome, result=result, error=error,
                                        summary=summary)
        return Job.from_doc(doc)

    def release(self, claim: Claim, reason: str = "worker stopped") -> None:
        """Give the job back to the queue now (graceful worker shutdown); a job whose cancel
        was requested is cancelled instead. Does not count as a lost attempt.

        Raises
        ------
        LeaseLost
            When the job is no longer running this attempt.
        """
        now = self.clock()
        with self.db.transaction() as tx:
            leases.release_claimed(tx, claim, now, reason)
