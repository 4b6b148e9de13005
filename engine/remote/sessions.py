"""The cell server's client sessions, the motions they start and the events they read.

A *session* is one client (a :class:`~engine.remote.link.Link`: all the connections of one
client process). Each has its own cursors into the server's numbered event logs, so every
client sees every device and wrist event once, and the set of motions it started, which are
cancelled when its last connection closes (nobody supervises them any more).

Not thread-safe by itself: the server calls it under its cell lock.
"""

from __future__ import annotations

import itertools
import logging
from collections import OrderedDict, deque
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Generic, TypeVar

from ..errors import BadInput
from ..ports import Motion, MotionStatus
from .wire import MotionRef

log = logging.getLogger(__name__)

#: Events kept for clients that read late.
EVENT_BUFFER = 10_000
#: Motions remembered for status reads (the oldest are forgotten first).
MOTION_BUFFER = 2_000

T = TypeVar("T")


class EventLog(Generic[T]):
    """Numbered events, the newest :data:`EVENT_BUFFER` of them; readers keep a cursor."""

    def __init__(self) -> None:
        self._items: deque[tuple[int, T]] = deque(maxlen=EVENT_BUFFER)
        #: Number of the newest event (0 before the first).
        self.seq = 0

    def extend(self, items: Iterable[T]) -> None:
        for item in items:
            self.seq += 1
            self._items.append((self.seq, item))

    def since(self, cursor: int) -> list[T]:
        """The events after number ``cursor``, oldest first."""
        return [e for s, e in self._items if s > cursor]


@dataclass
class Session:
    """One client: its cursors into the event logs and the motions it started."""

    event_seq: int
    wrist_seq: int
    connections: int = 0
    motions: set[int] = field(default_factory=set)


class Sessions:
    """Every client session of a server and every motion they started."""

    def __init__(self) -> None:
        self._sessions: dict[int, Session] = {}
        self._ids = itertools.count(1)
        self._motions: OrderedDict[int, Motion] = OrderedDict()
        self._motion_ids = itertools.count(1)

    def __len__(self) -> int:
        return len(self._sessions)

    def get(self, sid: int | None) -> Session | None:
        return self._sessions.get(sid) if sid is not None else None

    def join(self, wanted: int, event_seq: int, wrist_seq: int) -> int:
        """A new connection of session ``wanted`` (a new session, reading events from the
        given cursors on, when there is no such session any more); returns its id."""
        sid = wanted if wanted in self._sessions else next(self._ids)
        s = self._sessions.setdefault(sid, Session(event_seq, wrist_seq))
        s.connections += 1
        return sid

    def leave(self, sid: int) -> bool:
        """A connection of session ``sid`` closed; when it was the last one the session ends
        and its running motions are cancelled. Returns True when the session ended."""
        s = self._sessions.get(sid)
        if s is None:
            return False
        s.connections -= 1
        if s.connections > 0:
            return False
        del self._sessions[sid]
        for mid in s.motions:
            m = self._motions.get(mid)
            try:
                if m is not None and m.status is MotionStatus.RUNNING:
                    log.warning("client session %d ended; cancelling its motion %d", sid, mid)
                    m.cancel()
            except Exception:   # a device that failed (or a cell closed under the server)
                log.exception("cancelling motion %d of client session %d failed", mid, sid)
        return True

    def keep(self, sid: int | None, motion: Motion) -> MotionRef:
        """Remember ``motion`` (started by session ``sid``); returns its reference."""
        mid = next(self._motion_ids)
        self._motions[mid] = motion
        while len(self._motions) > MOTION_BUFFER:
            self._motions.popitem(last=False)
        s = self.get(sid)
        if s is not None:
            s.motions.add(mid)
        return MotionRef(mid)

    def any_running(self) -> bool:
        """Whether a motion some client started is still running."""
        return any(m.status is MotionStatus.RUNNING for m in self._motions.values())

    def running_of_others(self, session: Session) -> int:
        """How many motions started by clients other than ``session`` are still running."""
        return sum(m.status is MotionStatus.RUNNING for mid, m in self._motions.items()
                   if mid not in session.motions)

    def motion(self, mid: int) -> Motion:
        """The motion of reference number ``mid`` (:class:`~engine.errors.BadInput` when it was
        forgotten or never existed)."""
        m = self._motions.get(int(mid))
        if m is None:
            raise BadInput(f"the cell server has no motion {mid} (too old?)")
        return m
