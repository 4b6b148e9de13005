"""Leases, claims and fencing: the transitions of a job document between workers.

A pick (:func:`claim_oldest`) turns the oldest matching ``queued`` job ``running``, increments
its ``attempt`` (the fencing token), opens an entry in ``attempts`` and sets a lease
(``lease_expires = now + lease``). Every later write of that attempt goes through
:func:`fenced`, which checks -- under the store lock, inside the caller's transaction -- that
the job is still running *that* attempt and otherwise raises
:class:`~engine.jobs.errors.LeaseLost`, so a zombie worker can never overwrite a newer attempt.

A running job whose lease expired (:func:`lease_expired`) is reaped by :func:`reap_expired`:
re-queued, or failed after ``max_attempts`` lost attempts, or cancelled when a cancel was
requested. :func:`finish_claimed` ends a job exactly once (a finished job is terminal);
:func:`release_claimed` hands it back gracefully (not a lost attempt).

The functions take an open :class:`~engine.store.Transaction` and a time ``now`` (POSIX s)
from the queue's clock; :class:`~engine.jobs.queue.JobQueue` validates and calls them.

Each writes the job's event log *before* the index (the store commits files in the order of
their last write), so a reader that sees a job's new state also sees the event that made it.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, cast

from tinydb.table import Table

from engine.store import Transaction

from .errors import LeaseLost
from .model import Claim, Outcome
from .records import PARAMS_FOLDER, RESULTS_FOLDER, add_event, index, put, require


def lease_expired(doc: Mapping[str, Any], now: float) -> bool:
    """Whether the job of ``doc`` is running on a lease that ended before ``now``."""
    return doc["state"] == "running" and (doc["lease_expires"] or 0.0) < now


def fenced(jobs: Table, claim: Claim) -> dict[str, Any]:
    """A copy of the claim's job document, if the job still runs the claim's attempt.

    Raises
    ------
    NotFound
        When the job no longer exists.
    LeaseLost
        When the job is no longer running this attempt (it was re-queued, picked again or
        finished).
    """
    doc = require(jobs, claim.job_id)
    if doc["state"] != "running" or int(doc["attempt"]) != claim.attempt:
        raise LeaseLost(
            f"job {claim.job_id} attempt {claim.attempt} lost its lease: the job is now "
            f"{doc['state']} at attempt {doc['attempt']}; this attempt's writes are "
            "discarded", name=claim.job_id, expected=claim.attempt,
            current=int(doc["attempt"]))
    return doc


def end_attempt(doc: dict[str, Any], now: float, outcome: str) -> None:
    """Close the current attempt's entry in ``doc["attempts"]`` (in place) with ``outcome``
    (a terminal state, ``"released"`` or ``"lease_expired"``) at time ``now``."""
    attempts = [dict(a) for a in doc["attempts"]]
    if attempts and attempts[-1]["attempt"] == doc["attempt"]:
        attempts[-1].update(ended_at=now, outcome=outcome)
    doc["attempts"] = attempts


def reap_expired(tx: Transaction, now: float) -> list[str]:
    """Re-queue, fail or cancel every running job whose lease expired; returns their ids.

    An expired attempt counts as lost: the job fails once ``max_attempts`` attempts were
    lost, and is cancelled instead when a cancel was requested.
    """
    jobs = index(tx)
    reaped: list[str] = []
    for d in jobs.all():
        if not lease_expired(d, now):
            continue
        doc = dict(d)
        end_attempt(doc, now, "lease_expired")
        lost = sum(1 for a in doc["attempts"] if a["outcome"] == "lease_expired")
        if doc["cancel_requested"]:
            doc.update(state="cancelled", finished_at=now, error="cancelled (its worker "
                       "stopped answering)")
        elif lost >= int(doc["max_attempts"]):
            doc.update(state="failed", finished_at=now,
                       error=f"its worker stopped answering {lost} times (lease expired)")
        else:
            doc["state"] = "queued"
        add_event(tx, doc["id"], now, "lease_expired", attempt=doc["attempt"],
                  worker=doc["lease_owner"], now_state=doc["state"])
        doc.update(lease_owner=None, lease_expires=None)
        put(jobs, doc)
        reaped.append(doc["id"])
    return reaped


def claim_oldest(tx: Transaction, owner: str, allowed: set[str] | None, now: float,
                 lease: float) -> Claim | None:
    """Reap expired leases, then claim the oldest queued job whose kind is ``allowed``.

    Parameters
    ----------
    tx : Transaction
        An open write transaction.
    owner : str
        Worker id stored as ``lease_owner`` and in the attempt entry.
    allowed : set of str or None
        Kinds the worker runs (None: any kind).
    now : float
        Current time (POSIX s).
    lease : float
        Lease length (s, > 0); the worker renews it by heartbeats and progress writes.

    Returns
    -------
    Claim or None
        The claim (with the job's parameters), or None when nothing is queued.
    """
    reap_expired(tx, now)
    jobs = index(tx)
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
    add_event(tx, doc["id"], now, "picked", attempt=attempt, worker=owner)
    put(jobs, doc)
    params = cast(dict[str, Any], tx.read_blob(PARAMS_FOLDER, doc["params"]))
    return Claim(job_id=doc["id"], attempt=attempt, owner=owner, kind=doc["kind"],
                 lease=float(lease), params=params)


def renew_lease(jobs: Table, claim: Claim, now: float, **changes: Any) -> dict[str, Any]:
    """Fence the claim, extend its lease to ``now + claim.lease`` and apply ``changes`` to
    the document; returns the stored document.

    Raises
    ------
    LeaseLost
        When the job is no longer running this attempt (nothing is written).
    """
    doc = fenced(jobs, claim)
    doc.update(changes, lease_expires=now + claim.lease)
    put(jobs, doc)
    return doc


def release_claimed(tx: Transaction, claim: Claim, now: float, reason: str) -> None:
    """Give the claim's job back to the queue (cancelled instead when a cancel was
    requested); the attempt ends ``"released"`` and does not count as lost.

    Raises
    ------
    LeaseLost
        When the job is no longer running this attempt.
    """
    jobs = index(tx)
    doc = fenced(jobs, claim)
    end_attempt(doc, now, "released")
    if doc["cancel_requested"]:
        doc.update(state="cancelled", finished_at=now, error="cancelled")
    else:
        doc["state"] = "queued"
    doc.update(lease_owner=None, lease_expires=None)
    add_event(tx, claim.job_id, now, "released", attempt=claim.attempt, reason=reason)
    put(jobs, doc)


def finish_claimed(tx: Transaction, claim: Claim, now: float, outcome: Outcome, *,
                   result: Any, error: str | None,
                   summary: Mapping[str, Any] | None) -> dict[str, Any]:
    """End the claim's attempt and its job with ``outcome``; returns the stored document.

    A ``succeeded`` job's ``result`` is stored as a blob; a result that is not plain JSON
    fails the job instead (with the reason as its error).

    Raises
    ------
    LeaseLost
        When the job is no longer running this attempt (nothing is written).
    """
    jobs = index(tx)
    doc = fenced(jobs, claim)
    ref = None
    if outcome == "succeeded":
        try:
            ref = tx.write_blob(RESULTS_FOLDER, result)
        except (TypeError, ValueError) as exc:
            outcome, error = "failed", f"result is not plain JSON: {exc}"
    doc.update(state=outcome, finished_at=now, lease_owner=None, lease_expires=None,
               result=ref, error=error, summary=None if summary is None else dict(summary))
    end_attempt(doc, now, outcome)
    add_event(tx, claim.job_id, now, "finished", attempt=claim.attempt, outcome=outcome,
              worker=claim.owner)
    put(jobs, doc)
    return doc
