"""A client's link to a cell server: one connection per thread, request ids, time limits.

Each thread of the client gets its own connection (one request at a time per connection), so a
thread waiting on the clock never holds up another one reading the arm. All connections of one
:class:`Link` belong to one *session* of the server: when the last of them closes (the client
process ended or was killed, or gave up on a stalled server), the server cancels the motions
the session started.

A request waits at most ``answer_timeout`` seconds (plus the cell time it asks to sleep, at the
server's rate). A server that does not answer in time is *stalled*: the connection is closed —
never reused, so a late answer cannot be read as the answer to a later request — and the caller
gets :class:`~engine.remote.errors.ServerStalled`; the next request opens a new connection.

While the server is known to be stalled (a request timed out and none was answered since), a
new connection waits at most :data:`PROBE_TIMEOUT` for the handshake, and a request that needs
one within :data:`PROBE_EVERY` of the last failed attempt fails at once: a run winding down
after a stall (safe stop, journal stamps) does not wait a full time limit at every call.
"""

from __future__ import annotations

import itertools
import socket
import threading
import time
from dataclasses import dataclass
from multiprocessing import AuthenticationError
from multiprocessing.connection import Connection
from typing import Any

from .errors import ServerGone, ServerStalled
from .wire import DEFAULT_STALL_LIMIT, Op, authenticate, shutdown

#: Seconds a request may take beyond the cell time it asks to wait for (the server's stall
#: limit, which its server file tells: :func:`engine.remote.connect`).
ANSWER_TIMEOUT = DEFAULT_STALL_LIMIT
#: Seconds a new connection waits for the handshake while the server is known to be stalled.
PROBE_TIMEOUT = 2.0
#: Seconds [wall] between two attempts to reach a server known to be stalled.
PROBE_EVERY = 1.0


@dataclass
class LinkStats:
    """What happened on a link.

    Attributes
    ----------
    requests : int
        Requests sent.
    connections : int
        Connections opened (one per thread, plus one after every break).
    timeouts : int
        Requests the server did not answer in time (each closed its connection).
    late_replies : int
        Replies to an earlier request that were dropped.
    """

    requests: int = 0
    connections: int = 0
    timeouts: int = 0
    late_replies: int = 0


class Link:
    """The transport of a :class:`~engine.remote.RemoteCell` (see the module docstring).

    Parameters
    ----------
    address : str
        The server's Unix socket.
    authkey : bytes
        The handshake key.
    connect_timeout : float
        [s] to connect and authenticate.
    answer_timeout : float
        [s] a request may wait for its answer beyond the cell time it sleeps.
    """

    def __init__(self, address: str, authkey: bytes, *, connect_timeout: float = 5.0,
                 answer_timeout: float = ANSWER_TIMEOUT) -> None:
        self.address = address
        self._authkey = authkey
        self.connect_timeout = float(connect_timeout)
        self.answer_timeout = float(answer_timeout)
        #: Cell seconds per wall second of the server (sleeps are budgeted with it).
        self.rate = 1.0
        self.stats = LinkStats()
        self._local = threading.local()
        self._conns: list[Connection] = []
        self._lock = threading.Lock()
        self._ids = itertools.count(1)
        self._session = 0
        self._closed = False
        #: time.monotonic() of the first unanswered time-out (None: the server answers).
        self._stalled_since: float | None = None
        self._probed_at = 0.0
        #: Requests waiting for their answer: id -> time.monotonic() by which one was due.
        self._due: dict[int, float] = {}

    def unanswered_for(self) -> float:
        """Seconds the oldest request now waiting is overdue (beyond the cell time it asked to
        sleep, at the server's rate); 0 when none waits. Sends nothing."""
        with self._lock:
            due = min(self._due.values(), default=None)
        return 0.0 if due is None else max(0.0, time.monotonic() - due)

    @property
    def stalled_for(self) -> float | None:
        """Seconds since a request to the server timed out with no answer since (None: the
        server answers)."""
        since = self._stalled_since
        return None if since is None else time.monotonic() - since

    # -- requests ---------------------------------------------------------------------------
    def request(self, op: Op, *args: Any, wait: float = 0.0) -> Any:
        """Send ``op`` and return the answer (or raise the error the server sent back).

        ``wait`` is the cell time [s] the request sleeps. Raises
        :class:`~engine.remote.errors.ServerStalled` after the time limit and
        :class:`~engine.remote.errors.ServerGone` when the connection breaks.
        """
        conn = self._connection()
        rid = next(self._ids)
        budget = self.answer_timeout + wait / self.rate
        self.stats.requests += 1
        try:
            conn.send((rid, op, args))
            start, left = time.monotonic(), budget
            with self._lock:
                self._due[rid] = start + wait / self.rate
            while True:
                if left <= 0.0 or not conn.poll(left):
                    self._drop(conn)
                    self.stats.timeouts += 1
                    self._unanswered(start)
                    raise ServerStalled(
                        f"the cell server did not answer {_what(op, args)} within "
                        f"{budget:.0f} s: it is stalled (`cell server status`); the connection "
                        "was closed and the next request opens a new one")
                got, status, value = _reply(conn)
                if got == rid:
                    break
                if isinstance(got, int) and 0 < got < rid:   # the answer to an earlier request
                    self.stats.late_replies += 1
                    left = budget - (time.monotonic() - start)
                    continue
                self._drop(conn)
                raise ServerGone(f"the cell server answered request {got!r} while this client "
                                 f"waited for {rid}; the connection was closed")
        except (OSError, EOFError) as exc:
            self._drop(conn)
            raise ServerGone(f"lost the connection to the cell server ({exc or 'closed'}); "
                             "the server keeps the cell safe; reconnect when it is back") from None
        finally:
            with self._lock:
                self._due.pop(rid, None)
        self._stalled_since = None
        if status == "err":
            raise value
        return value

    def call(self, path: str, method: str, args: tuple[Any, ...] = (),
             kwargs: dict[str, Any] | None = None) -> Any:
        """Call ``method`` of the device at ``path`` in the server (see
        :mod:`engine.remote.offer`)."""
        return self.request("call", path, method, args, kwargs or {})

    def close(self) -> None:
        """End every connection of this link (the server and the cell keep running).

        This thread's connection is closed; another thread's is shut down, and closed by that
        thread when it next uses it (or when the thread ends).
        """
        self._closed = True
        with self._lock:
            conns, self._conns = self._conns, []
        mine = getattr(self._local, "conn", None)
        self._local.conn = None
        for c in conns:
            shutdown(c)
        if mine is not None:
            mine.close()

    # -- connections ------------------------------------------------------------------------
    def open(self) -> Connection:
        """A new authenticated connection outside the session (for a subscription).

        Raises :class:`~engine.remote.errors.ServerStalled` when the server accepts the socket
        but does not complete the handshake in time (its process is stopped or starved), and
        :class:`~engine.remote.errors.ServerGone` when nothing listens.
        """
        if self._closed:
            raise ServerGone("this connection to the cell server was closed")
        stalled = self.stalled_for
        timeout = self.connect_timeout
        if stalled is not None:
            if time.monotonic() - self._probed_at < PROBE_EVERY:
                raise ServerStalled(f"the cell server has not answered for {stalled:.0f} s: it "
                                    "is stalled (`cell server status`)")
            timeout = min(timeout, PROBE_TIMEOUT)
        try:
            return _handshake(self.address, self._authkey, timeout, self.answer_timeout)
        except AuthenticationError:
            raise ServerGone(f"the cell server at {self.address} refused this client (wrong "
                             "key: is the server file stale? `cell server status`)") from None
        except (TimeoutError, BlockingIOError):
            self._unanswered(time.monotonic() - timeout)
            raise ServerStalled(f"the cell server at {self.address} accepted no connection "
                                f"within {timeout:.0f} s: it is stalled (`cell server status`)"
                                ) from None
        except (OSError, EOFError) as exc:
            raise ServerGone(f"cannot reach the cell server at {self.address} ({exc}); start "
                             "it with `cell server start`") from None

    def _connection(self) -> Connection:
        conn: Connection | None = getattr(self._local, "conn", None)
        if conn is not None:
            return conn
        conn = self.open()
        try:
            conn.send((0, "open", (self._session,)))
            if not conn.poll(self.connect_timeout):
                self._unanswered(time.monotonic() - self.connect_timeout)
                raise ServerStalled(f"the cell server at {self.address} did not answer within "
                                    f"{self.connect_timeout:.0f} s: it is stalled "
                                    "(`cell server status`)")
            _, status, sid = _reply(conn)
            if status != "ok":
                raise sid
        except (OSError, EOFError) as exc:
            conn.close()
            raise ServerGone(f"the cell server at {self.address} closed the connection "
                             f"({exc or 'closed'})") from None
        except BaseException:
            conn.close()
            raise
        self._session = int(sid)
        self.stats.connections += 1
        with self._lock:
            self._conns.append(conn)
        self._local.conn = conn
        return conn

    def _unanswered(self, since: float) -> None:
        """The server left a request or a handshake unanswered since ``since``
        (time.monotonic()): it is known stalled until it answers again."""
        if self._stalled_since is None:
            self._stalled_since = since
        self._probed_at = time.monotonic()

    def _drop(self, conn: Connection) -> None:
        """Close a connection that timed out or broke; this thread's next request reconnects.

        When it was the link's last connection, the next one opens a new session: the server
        ends the old one when it notices the close and cancels its motions (nobody supervises
        them any more), whichever connection it sees first.
        """
        self._local.conn = None
        with self._lock:
            if conn in self._conns:
                self._conns.remove(conn)
            if not self._conns:
                self._session = 0
        shutdown(conn)      # the server sees the close at once, even with a reply in flight
        conn.close()


def _reply(conn: Connection) -> tuple[Any, str, Any]:
    """The next reply on ``conn``; :class:`OSError` (the link is dropped) for one this client
    cannot read (a server of another version)."""
    try:
        got, status, value = conn.recv()
    except (OSError, EOFError):
        raise
    except Exception as exc:
        raise OSError(f"an answer this client cannot read: {exc!r:.100}; a cell server of "
                      "another version?") from None
    return got, status, value


def _what(op: str, args: tuple[Any, ...]) -> str:
    if op == "call" and len(args) >= 2:
        return f"{args[0] or 'cell'}.{args[1]}"
    return op


def _handshake(address: str, authkey: bytes, timeout: float, read_timeout: float
               ) -> Connection:
    """Connect and authenticate like :func:`multiprocessing.connection.Client`, but give up
    after ``timeout`` seconds when the server does not answer; afterwards a message that stops
    half-way fails after ``read_timeout`` seconds instead of blocking its reader."""
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        sock.settimeout(timeout)
        sock.connect(address)
        sock.settimeout(None)
    except BaseException:
        sock.close()
        raise
    return authenticate(sock, authkey, timeout, server=False, read_timeout=read_timeout)
