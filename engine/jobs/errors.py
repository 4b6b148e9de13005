"""Errors of the job queue (all :class:`~engine.errors.EngineError`)."""

from __future__ import annotations

from engine.errors import Conflict, EngineError


class LeaseLost(Conflict):
    """A worker wrote for an attempt that no longer holds the job's lease (fencing).

    Raised by heartbeats, progress writes and completion when the job was re-queued after its
    lease expired (and possibly picked by another worker), released, or already finished. The
    worker abandons the attempt; nothing of it is written.
    """


class JobCancelled(EngineError):
    """The operator asked to cancel the job; raised inside the runner by its progress calls."""

    kind = "error"


class JobInterrupted(EngineError):
    """The worker is shutting down and released the job; raised inside the runner."""

    kind = "error"
