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
"""

from __future__ import annotations

import getpass
import os
import secrets
import socket
import time
from collections.abc import Callable, Iterable, Mapping
from datetime import UTC, datetime
from typing import Any, cast

from tinydb.table import Table

from engine.errors import BadInput, NotFound
from engine.store import Database, Transaction, get_doc, new_doc, remove_doc

from .errors import LeaseLost
from .model import STATES, TERMINAL, Claim, Job, Outcome

INDEX_FILE = "jobs/index"
INDEX_TABLE = "jobs"
PARAMS_FOLDER = "job_params"
RESULTS_FOLDER = "job_results"
#: Largest number of progress records kept per job (the oldest are dropped).
MAX_PROGRESS = 1000
#: Default lease (s): a worker silent for this long is presumed dead.
DEFAULT_LEASE = 15.0


def _job_file(job_id: str) -> str:
    return f"jobs/{job_id}"


def default_user() -> str:
    """``user@host`` of this process (who submitted or which worker)."""
    try:
        user = getpass.getuser()
    except (KeyError, OSError):
        user = str(os.getuid()) if hasattr(os, "getuid") else "unknown"
    return f"{user}@{socket.gethostname()}"


def new_job_id(now: float) -> str:
    """Sortable unique id: ``j<UTC yyyymmdd-HHMMSS>-<6 hex>``."""
    stamp = datetime.fromtimestamp(now, tz=UTC).strftime("%Y%m%d-%H%M%S")
    return f"j{stamp}-{secrets.token_hex(3)}"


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
            jobs = self._index(tx)
            job_id = new_job_id(now)
            while get_doc(jobs, job_id) is not None:
                job_id = new_job_id(now)
            doc: dict[str, Any] = {
                "id": job_id, "kind": kind, "label": label, "state": "queued",
                "submitted_at": now, "submitted_by": submitted_by or default_user(),
                "params": ref, "attempt": 0, "max_attempts": int(max_attempts),
                "lease_owner": None, "lease_expires": None, "started_at": None,
                "finished_at": None, "cancel_requested": False, "progress": None,
                "error": None, "result": None, "summary": None, "attempts": [],
            }
            jobs.insert(new_doc(doc, job_id))
            self._event(tx, job_id, now, "submitted", by=doc["submitted_by"])
        return Job.from_doc(doc)

    def list_jobs(self, states: Iterable[str] | None = None) -> list[Job]:
        """Every job (oldest first), optionally only those in ``states``."""
        wanted = None if states is None else set(states)
        if wanted is not None and not wanted <= set(STATES):
            raise BadInput(f"Expected job states from {list(STATES)}, got {sorted(wanted)}")
        with self.db.snapshot() as tx:
            docs = [dict(d) for d in self._index(tx).all()]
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
            doc = get_doc(self._index(tx), full)
        if doc is None:
            raise NotFound(f"no job {job_id!r}; `cell jobs ls` lists the jobs")
        return Job.from_doc(dict(doc))

    def params(self, job_id: str) -> dict[str, Any]:
        """Parameters the job was submitted with."""
        full = self.resolve(job_id)
        with self.db.snapshot() as tx:
            doc = self._require(self._index(tx), full)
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
            doc = self._require(self._index(tx), full)
            if doc.get("result") is None:
                why = f"it is {doc['state']}" + (f": {doc['error']}" if doc.get("error") else "")
                raise NotFound(f"job {full} has no result ({why})")
            return cast(dict[str, Any], tx.read_blob(RESULTS_FOLDER, doc["result"]))

    def progress_history(self, job_id: str) -> list[dict[str, Any]]:
        """Progress records of the job, oldest first (at most :data:`MAX_PROGRESS`)."""
        full = self.resolve(job_id)
        with self.db.snapshot() as tx:
            return [dict(r) for r in tx.table(_job_file(full), "progress", keyed=False).all()]

    def events(self, job_id: str) -> list[dict[str, Any]]:
        """Life-cycle events of the job (submitted, picked, requeued, finished, ...)."""
        full = self.resolve(job_id)
        with self.db.snapshot() as tx:
            return [dict(r) for r in tx.table(_job_file(full), "events", keyed=False).all()]

    # -- operator actions --------------------------------------------------------------------
    def cancel(self, job_id: str) -> Job:
        """Cancel a queued job now, or ask a running job's runner to stop.

        A finished job is returned unchanged.
        """
        full = self.resolve(job_id)
        now = self.clock()
        with self.db.transaction() as tx:
            jobs = self._index(tx)
            doc = self._require(jobs, full)
            if doc["state"] == "queued":
                doc.update(state="cancelled", finished_at=now, cancel_requested=True,
                           error="cancelled before it started")
                self._event(tx, full, now, "cancelled")
            elif doc["state"] == "running" and not doc["cancel_requested"]:
                doc["cancel_requested"] = True
                self._event(tx, full, now, "cancel_requested")
            self._put(jobs, doc)
        return Job.from_doc(doc)

    def prune(self, older_than: float) -> list[str]:
        """Delete finished jobs that ended more than ``older_than`` seconds ago (their
        documents, progress and events; result blobs stay, content-addressed). Returns ids."""
        if not older_than >= 0.0:
            raise BadInput(f"Expected an age >= 0 s, got {older_than!r}")
        cutoff = self.clock() - older_than
        with self.db.transaction() as tx:
            jobs = self._index(tx)
            old = [str(d["id"]) for d in jobs.all() if d["state"] in TERMINAL
                   and (d["finished_at"] or 0.0) < cutoff]
            for job_id in old:
                remove_doc(jobs, job_id)
                if tx.file_exists(_job_file(job_id)):
                    tx.delete_file(_job_file(job_id))
        return old

    # -- worker side ------------------------------------------------------------------------
    def has_work(self, kinds: Iterable[str] | None = None) -> bool:
        """Cheap lock-free check: is any job queued (or running with an expired lease)?"""
        allowed = None if kinds is None else set(kinds)
        now = self.clock()
        with self.db.snapshot() as tx:
            docs = self._index(tx).all()
        for doc in docs:
            if allowed is not None and doc["kind"] not in allowed:
                continue
            if doc["state"] == "queued" or (doc["state"] == "running"
                                            and (doc["lease_expires"] or 0.0) < now):
                return True
        return False

    def requeue_expired(self) -> list[str]:
        """Re-queue (or fail / cancel) every running job whose lease expired; returns their ids."""
        with self.db.transaction() as tx:
            return self._reap(tx, self.clock())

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
            self._reap(tx, now)
            jobs = self._index(tx)
            queued = [d for d in jobs.all() if d["state"] == "queued"
                      and (allowed is None or d["kind"] in allowed)]
            if not queued:
                return None
            doc = dict(min(queued, key=lambda d: (d["submitted_at"], d["id"])))
            attempt = int(doc["attempt"]) + 1
            doc.update(state="running", attempt=attempt, lease_owner=owner,
                       lease_expires=now + lease, started_at=doc["started_at"] or now)
            doc["attempts"] = [*doc["attempts"], {"attempt": attempt, "worker": owner,
                                                  "started_at": now, "ended_at": None,
                                                  "outcome": None}]
            self._put(jobs, doc)
            self._event(tx, doc["id"], now, "picked", attempt=attempt, worker=owner)
            params = cast(dict[str, Any], tx.read_blob(PARAMS_FOLDER, doc["params"]))
        return Claim(job_id=doc["id"], attempt=attempt, owner=owner, kind=doc["kind"],
                     lease=float(lease), params=params)

    def heartbeat(self, claim: Claim) -> bool:
        """Renew the claim's lease; returns whether a cancel was requested.

        Raises
        ------
        LeaseLost
            When the job is no longer running this attempt.
        """
        now = self.clock()
        with self.db.transaction() as tx:
            jobs = self._index(tx)
            doc = self._fenced(jobs, claim)
            doc["lease_expires"] = now + claim.lease
            self._put(jobs, doc)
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
            jobs = self._index(tx)
            doc = self._fenced(jobs, claim)
            rec = {**record, "attempt": claim.attempt}
            history = tx.table(_job_file(claim.job_id), "progress", keyed=False)
            history.insert(rec)
            if len(history) > MAX_PROGRESS:
                history.remove(doc_ids=[min(r.doc_id for r in history.all())])
            doc.update(progress=rec, lease_expires=now + claim.lease)
            self._put(jobs, doc)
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
            jobs = self._index(tx)
            doc = self._fenced(jobs, claim)
            ref = None
            if outcome == "succeeded":
                try:
                    ref = tx.write_blob(RESULTS_FOLDER, result)
                except (TypeError, ValueError) as exc:
                    outcome, error = "failed", f"result is not plain JSON: {exc}"
            doc.update(state=outcome, finished_at=now, lease_owner=None, lease_expires=None,
                       result=ref, error=error,
                       summary=None if summary is None else dict(summary))
            self._end_attempt(doc, now, outcome)
            self._put(jobs, doc)
            self._event(tx, claim.job_id, now, "finished", attempt=claim.attempt,
                        outcome=outcome, worker=claim.owner)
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
            jobs = self._index(tx)
            doc = self._fenced(jobs, claim)
            self._end_attempt(doc, now, "released")
            if doc["cancel_requested"]:
                doc.update(state="cancelled", finished_at=now, error="cancelled")
            else:
                doc["state"] = "queued"
            doc.update(lease_owner=None, lease_expires=None)
            self._put(jobs, doc)
            self._event(tx, claim.job_id, now, "released", attempt=claim.attempt,
                        reason=reason)

    # -- internals --------------------------------------------------------------------------
    @staticmethod
    def _index(tx: Transaction) -> Table:
        return tx.table(INDEX_FILE, INDEX_TABLE)

    @staticmethod
    def _require(jobs: Table, job_id: str) -> dict[str, Any]:
        doc = get_doc(jobs, job_id)
        if doc is None:
            raise NotFound(f"no job {job_id!r}; `cell jobs ls` lists the jobs")
        return dict(doc)

    @staticmethod
    def _put(jobs: Table, doc: dict[str, Any]) -> None:
        remove_doc(jobs, doc["id"])
        jobs.insert(new_doc(doc, doc["id"]))

    def _fenced(self, jobs: Table, claim: Claim) -> dict[str, Any]:
        doc = self._require(jobs, claim.job_id)
        if doc["state"] != "running" or int(doc["attempt"]) != claim.attempt:
            raise LeaseLost(
                f"job {claim.job_id} attempt {claim.attempt} lost its lease: the job is now "
                f"{doc['state']} at attempt {doc['attempt']}; this attempt's writes are "
                "discarded", name=claim.job_id, expected=claim.attempt,
                current=int(doc["attempt"]))
        return doc

    @staticmethod
    def _end_attempt(doc: dict[str, Any], now: float, outcome: str) -> None:
        attempts = [dict(a) for a in doc["attempts"]]
        if attempts and attempts[-1]["attempt"] == doc["attempt"]:
            attempts[-1].update(ended_at=now, outcome=outcome)
        doc["attempts"] = attempts

    def _reap(self, tx: Transaction, now: float) -> list[str]:
        jobs = self._index(tx)
        reaped: list[str] = []
        for d in jobs.all():
            if d["state"] != "running" or (d["lease_expires"] or 0.0) >= now:
                continue
            doc = dict(d)
            self._end_attempt(doc, now, "lease_expired")
            lost = sum(1 for a in doc["attempts"] if a["outcome"] == "lease_expired")
            if doc["cancel_requested"]:
                doc.update(state="cancelled", finished_at=now, error="cancelled (its worker "
                           "stopped answering)")
            elif lost >= int(doc["max_attempts"]):
                doc.update(state="failed", finished_at=now,
                           error=f"its worker stopped answering {lost} times (lease expired)")
            else:
                doc["state"] = "queued"
            self._event(tx, doc["id"], now, "lease_expired", attempt=doc["attempt"],
                        worker=doc["lease_owner"], now_state=doc["state"])
            doc.update(lease_owner=None, lease_expires=None)
            self._put(jobs, doc)
            reaped.append(doc["id"])
        return reaped

    @staticmethod
    def _event(tx: Transaction, job_id: str, now: float, event: str, **info: Any) -> None:
        tx.table(_job_file(job_id), "events", keyed=False).insert(
            {"t": now, "event": event, **info})
