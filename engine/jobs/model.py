"""Values of the job queue: states, the :class:`Job` view of a stored document, claims.

A job document (keyed table ``jobs`` of the table file ``jobs/index``) holds::

    {"id", "kind", "label", "state", "submitted_at", "submitted_by", "params" (blob ref),
     "attempt" (int, 0 until first picked; the fencing token), "max_attempts",
     "lease_owner", "lease_expires" (epoch s), "started_at", "finished_at",
     "cancel_requested", "progress" (latest record or None), "error", "result" (blob ref),
     "summary", "attempts" (one entry per attempt: attempt, worker, started_at, ended_at,
     outcome)}

Times are POSIX seconds from the queue's clock (``time.time`` by default): leases are compared
across processes on one host.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal, cast, get_args

JobState = Literal["queued", "running", "succeeded", "failed", "cancelled"]
#: Every state, in life-cycle order.
STATES: tuple[JobState, ...] = get_args(JobState)
#: States a job never leaves.
TERMINAL: frozenset[str] = frozenset({"succeeded", "failed", "cancelled"})
#: Outcomes a runner's attempt can end with (the job's final state).
Outcome = Literal["succeeded", "failed", "cancelled"]
#: Keys of a progress record besides its time ``t``.
PROGRESS_KEYS = ("iteration", "objective", "violation", "message", "fraction")


@dataclass(frozen=True)
class Job:
    """Read-only view of one job (see the module docstring for the fields)."""

    id: str
    kind: str
    label: str
    state: JobState
    submitted_at: float
    submitted_by: str
    attempt: int
    max_attempts: int
    lease_owner: str | None
    lease_expires: float | None
    started_at: float | None
    finished_at: float | None
    cancel_requested: bool
    progress: dict[str, Any] | None
    error: str | None
    summary: dict[str, Any] | None
    has_result: bool
    attempts: list[dict[str, Any]] = field(default_factory=list)

    @property
    def done(self) -> bool:
        """Whether the job reached a terminal state."""
        return self.state in TERMINAL

    def lease_expired(self, now: float) -> bool:
        """Running with a lease older than ``now`` (its worker is presumed dead)."""
        return self.state == "running" and (self.lease_expires or 0.0) < now

    @classmethod
    def from_doc(cls, doc: dict[str, Any]) -> Job:
        """The view of a stored job document."""
        return cls(
            id=str(doc["id"]), kind=str(doc["kind"]), label=str(doc.get("label", "")),
            state=cast(JobState, doc["state"]), submitted_at=float(doc["submitted_at"]),
            submitted_by=str(doc.get("submitted_by", "")), attempt=int(doc["attempt"]),
            max_attempts=int(doc["max_attempts"]), lease_owner=doc.get("lease_owner"),
            lease_expires=doc.get("lease_expires"), started_at=doc.get("started_at"),
            finished_at=doc.get("finished_at"),
            cancel_requested=bool(doc.get("cancel_requested", False)),
            progress=doc.get("progress"), error=doc.get("error"), summary=doc.get("summary"),
            has_result=doc.get("result") is not None,
            attempts=[dict(a) for a in doc.get("attempts", [])])

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON types (``--json`` output); :meth:`from_dict` round-trips."""
        return {
            "id": self.id, "kind": self.kind, "label": self.label, "state": self.state,
            "submitted_at": self.submitted_at, "submitted_by": self.submitted_by,
            "attempt": self.attempt, "max_attempts": self.max_attempts,
            "lease_owner": self.lease_owner, "lease_expires": self.lease_expires,
            "started_at": self.started_at, "finished_at": self.finished_at,
            "cancel_requested": self.cancel_requested, "progress": self.progress,
            "error": self.error, "summary": self.summary, "has_result": self.has_result,
            "attempts": [dict(a) for a in self.attempts],
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Job:
        """Inverse of :meth:`to_dict`."""
        return cls(**{k: d[k] for k in cls.__dataclass_fields__})


@dataclass(frozen=True)
class Claim:
    """A worker's hold on one attempt of a job (returned by ``JobQueue.pick``).

    ``attempt`` is the fencing token: every write for the job carries it and is refused
    (:class:`~engine.jobs.errors.LeaseLost`) once the job moved on to another attempt.
    """

    job_id: str
    attempt: int
    owner: str
    kind: str
    lease: float
    params: dict[str, Any]


def progress_record(t: float, *, iteration: int | None = None, objective: float | None = None,
                    violation: float | None = None, message: str | None = None,
                    fraction: float | None = None) -> dict[str, Any]:
    """A progress record with plain JSON values (non-finite numbers become None).

    Parameters
    ----------
    t : float
        Time of the record (POSIX s).
    iteration : int, optional
        Solver iteration (counted over the whole job).
    objective : float, optional
        Current objective value.
    violation : float, optional
        Largest constraint violation (units of the job kind, m or rad for layouts).
    message : str, optional
        One-line status text.
    fraction : float, optional
        Estimated completion in [0, 1] (None: unknown, the bar is indeterminate).
    """

    def num(v: float | None) -> float | None:
        return None if v is None or not math.isfinite(float(v)) else float(v)

    frac = num(fraction)
    return {"t": float(t), "iteration": None if iteration is None else int(iteration),
            "objective": num(objective), "violation": num(violation),
            "message": None if message is None else str(message)[:500],
            "fraction": None if frac is None else min(max(frac, 0.0), 1.0)}
