"""Push: the cell server publishes what changes to its subscribers, so views need not poll.

Topics (:data:`TOPICS`)
-----------------------
``"state"``
    :class:`StateUpdate`, a :class:`~engine.reading.CellReading` whenever a device state
    changed, at most :data:`STATE_RATE` times a second (the first one at once: the current state).
``"events"``, ``"wrist"``
    :class:`EventsUpdate` / :class:`WristUpdate`: the device and wrist events the server
    collected, in order; every subscriber sees every one.
``"store"``
    :class:`StoreUpdate` whenever the store's change stamp changed (the server polls a cheap
    stamp, e.g. :meth:`engine.store.Database.change_stamp`; the first one at once).

A subscription has its own connection and thread in the client (:class:`Subscription`) and in
the server (:class:`Subscriber`): a slow or vanished subscriber holds up nobody, and is dropped
(its connection closed) when it falls :data:`MAX_PENDING` updates behind or stops reading. An
idle stream carries a heartbeat every :data:`HEARTBEAT` seconds, so a client notices a stalled
server.
"""

from __future__ import annotations

import logging
import threading
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from multiprocessing.connection import Connection
from typing import Any, Literal

from ..errors import BadInput
from ..events import DeviceEvent, WristEvent
from ..reading import CellReading, same_state
from .errors import ServerGone
from .link import Link
from .wire import shutdown

log = logging.getLogger(__name__)

Topic = Literal["state", "events", "wrist", "store"]
TOPICS: tuple[Topic, ...] = ("state", "events", "wrist", "store")
#: Most state updates a second.
STATE_RATE = 30.0
#: Seconds between two heartbeats of an idle stream.
HEARTBEAT = 1.0
#: Updates a subscriber may fall behind before it is dropped.
MAX_PENDING = 2_000


@dataclass(frozen=True)
class StateUpdate:
    """The device states changed."""

    reading: CellReading


@dataclass(frozen=True)
class EventsUpdate:
    """Device events, oldest first."""

    events: tuple[DeviceEvent, ...]


@dataclass(frozen=True)
class WristUpdate:
    """Wrist events, oldest first."""

    events: tuple[WristEvent, ...]


@dataclass(frozen=True)
class StoreUpdate:
    """The store changed; ``stamp`` is its new change stamp."""

    stamp: Any


Update = StateUpdate | EventsUpdate | WristUpdate | StoreUpdate
_TOPIC_OF: dict[type, Topic] = {StateUpdate: "state", EventsUpdate: "events",
                                WristUpdate: "wrist", StoreUpdate: "store"}


@dataclass(frozen=True)
class Heartbeat:
    """Sent on an idle stream (never given to the subscriber's callback)."""


def check_topics(topics: Iterable[str]) -> tuple[Topic, ...]:
    """``topics`` as a tuple of known topics, or :class:`~engine.errors.BadInput`."""
    out = (topics,) if isinstance(topics, str) else tuple(topics)
    unknown = [t for t in out if t not in TOPICS]
    if unknown or not out:
        raise BadInput(f"Expected topics among {list(TOPICS)}, got {list(out)!r}")
    return out  # type: ignore[return-value]


# -- server side ---------------------------------------------------------------------------------
class Subscriber:
    """The server's queue of updates for one subscription (filled by the ticker, emptied by the
    subscription's own thread). A newer state update replaces one still waiting."""

    def __init__(self, topics: tuple[Topic, ...]) -> None:
        self.topics = frozenset(topics)
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._items: deque[Update] = deque()
        self._state: StateUpdate | None = None
        self.overflowed = False

    def put(self, update: Update) -> None:
        if _TOPIC_OF[type(update)] not in self.topics:
            return
        with self._lock:
            if isinstance(update, StateUpdate):
                self._state = update
            elif len(self._items) >= MAX_PENDING:
                self.overflowed = True
            else:
                self._items.append(update)
        self._wake.set()

    def take(self, timeout: float) -> list[Update]:
        """What waits (at most ``timeout`` s for something); empty when nothing came."""
        self._wake.wait(timeout)
        with self._lock:
            self._wake.clear()
            out: list[Update] = list(self._items)
            self._items.clear()
            if self._state is not None:
                out.append(self._state)
                self._state = None
        return out


class Publisher:
    """Fan-out of updates to every :class:`Subscriber` (thread-safe)."""

    def __init__(self, state_rate: float = STATE_RATE) -> None:
        self.state_period = 1.0 / float(state_rate)
        self._lock = threading.Lock()
        self._subscribers: list[Subscriber] = []
        self._last_state: CellReading | None = None
        self._state_at = -float("inf")
        self.published = 0

    def add(self, topics: tuple[Topic, ...]) -> Subscriber:
        sub = Subscriber(topics)
        with self._lock:
            self._subscribers.append(sub)
        return sub

    def remove(self, sub: Subscriber) -> None:
        with self._lock:
            if sub in self._subscribers:
                self._subscribers.remove(sub)

    def __len__(self) -> int:
        return len(self._subscribers)

    def wants(self, topic: Topic) -> bool:
        """Whether any subscriber takes ``topic``."""
        return any(topic in s.topics for s in self._subscribers)

    def publish(self, update: Update) -> None:
        with self._lock:
            subs = list(self._subscribers)
        for s in subs:
            s.put(update)
        self.published += 1

    def state_due(self, now: float) -> bool:
        """Whether a state subscriber exists and the last state check is a period old."""
        return now - self._state_at >= self.state_period and self.wants("state")

    def offer_state(self, reading: CellReading, now: float) -> None:
        """Publish ``reading`` if the device states differ from the last one published."""
        self._state_at = now
        if self._last_state is None or not same_state(self._last_state, reading):
            self._last_state = reading
            self.publish(StateUpdate(reading))


def stream(conn: Connection, sub: Subscriber, stopped: Callable[[], bool]) -> None:
    """Send ``sub``'s updates on ``conn`` until the client closes it, falls behind, or
    ``stopped()`` (the server's subscription thread)."""
    while not stopped():
        items: list[Any] = list(sub.take(HEARTBEAT))
        if sub.overflowed:
            log.warning("a subscriber fell %d updates behind: dropped", MAX_PENDING)
            return
        try:
            for item in items or [Heartbeat()]:
                conn.send(item)
            if conn.poll(0):        # a subscriber sends nothing: it closed its end
                return
        except (OSError, EOFError, ValueError):
            return


# -- client side ---------------------------------------------------------------------------------
class Subscription:
    """Updates of a cell server delivered to ``on_update`` from a thread of its own.

    Parameters
    ----------
    link : Link
        The client's link (the subscription opens a connection of its own).
    on_update : callable
        ``on_update(update)`` with each :data:`Update`, in order, from the subscription's
        thread (an exception it raises is logged and the stream goes on).
    topics : sequence of str
        Among :data:`TOPICS`.
    on_lost : callable, optional
        ``on_lost(reason)`` once, when the stream ends without :meth:`close` (the server
        stopped, or sent nothing, not even a heartbeat, for the link's answer timeout).
    """

    def __init__(self, link: Link, on_update: Callable[[Update], None],
                 topics: Iterable[str] = TOPICS,
                 on_lost: Callable[[str], None] | None = None) -> None:
        self.topics = check_topics(topics)
        self._on_update = on_update
        self._on_lost = on_lost
        self._timeout = max(link.answer_timeout, 3 * HEARTBEAT)
        self._closed = False
        #: Why the stream ended ("" while it runs or after :meth:`close`).
        self.lost = ""
        #: Updates delivered so far.
        self.received = 0
        conn = link.open()
        try:
            conn.send((1, "subscribe", (self.topics,)))
            if not conn.poll(link.connect_timeout):
                raise ServerGone(f"the cell server at {link.address} did not accept the "
                                 f"subscription within {link.connect_timeout:.0f} s")
            _, status, value = conn.recv()
            if status != "ok":
                raise value
        except (OSError, EOFError) as exc:
            conn.close()
            raise ServerGone(f"the cell server closed the subscription ({exc or 'closed'})"
                             ) from None
        except BaseException:
            conn.close()
            raise
        self._conn = conn
        self._conn_lock = threading.Lock()
        self._thread = threading.Thread(target=self._run, name="cell-subscription", daemon=True)
        self._thread.start()

    @property
    def active(self) -> bool:
        """True while updates arrive."""
        return self._thread.is_alive()

    def close(self, timeout: float = 2.0) -> None:
        """End the subscription (the server drops it; other subscribers are not affected)."""
        self._closed = True
        with self._conn_lock:
            if not self._conn.closed:
                shutdown(self._conn)      # the subscription's thread wakes and closes it
        if self._thread is not threading.current_thread():
            self._thread.join(timeout)

    def __enter__(self) -> Subscription:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _run(self) -> None:
        try:
            reason = self._stream()
        finally:
            with self._conn_lock:
                self._conn.close()
        if self._closed:
            return
        self.lost = reason
        if self._on_lost is not None:
            try:
                self._on_lost(reason)
            except Exception:
                log.exception("a subscriber's on_lost callback failed")

    def _stream(self) -> str:
        """Deliver updates until the stream ends; returns why ("" after :meth:`close`)."""
        reason = ""
        while not self._closed:
            try:
                if not self._conn.poll(self._timeout):
                    reason = (f"the cell server sent nothing for {self._timeout:.0f} s: it is "
                              "stalled")
                    break
                item = self._conn.recv()
            except (OSError, EOFError, ValueError) as exc:
                reason = f"the cell server closed the subscription ({exc or 'closed'})"
                break
            if isinstance(item, Heartbeat):
                continue
            self.received += 1
            try:
                self._on_update(item)
            except Exception:
                log.exception("a subscriber's callback failed on %s", type(item).__name__)
        return reason
