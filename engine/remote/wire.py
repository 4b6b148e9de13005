"""The messages and the connection handshake shared by the cell server and its clients.

Messages
--------
Every message is a pickled tuple on a :class:`multiprocessing.connection.Connection`:

* a request ``(id, op, args)``: ``id`` an int the client never reuses on that connection,
  ``op`` one of :data:`OPS`, ``args`` a tuple;
* its reply ``(id, status, value)``: the request's ``id``, ``status`` ``"ok"`` (``value`` is
  the answer) or ``"err"`` (``value`` is the exception to raise in the client). A reply the
  server could not match to a request carries the id ``-1``.

A client waits for the reply with its own id and drops any other (a late answer to a request
that timed out); after a time-out it closes the connection, so a late answer is never read
as the answer to a later request. The server in turn drops a request whose client closed the
connection after sending it (:func:`peer_closed`: it gave up on a stalled server), so a motion
asked for before a stall never starts after it. A ``subscribe`` request turns its connection
into a stream of updates from the server (:mod:`engine.remote.push`).

Handshake
---------
The HMAC challenge of :mod:`multiprocessing.connection` (what ``Listener``/``Client`` do), run
on a plain Unix socket with a kernel receive timeout (``SO_RCVTIMEO``), so neither side waits
forever on a peer that never answers.
"""

from __future__ import annotations

import os
import socket
import struct
from dataclasses import dataclass
from multiprocessing.connection import Connection, answer_challenge, deliver_challenge
from typing import Literal

#: The requests a server understands.
Op = Literal["open", "hello", "call", "now", "sleep", "motion", "cancel", "stats", "subscribe"]
OPS: tuple[Op, ...] = ("open", "hello", "call", "now", "sleep", "motion", "cancel", "stats",
                       "subscribe")
#: Version of this protocol, told in the server's hello (a client refuses another one).
WIRE_VERSION = 2
#: Id of a reply to a request the server could not read.
NO_ID = -1
#: Seconds [wall] a client waits for an answer (beyond the cell time it asks to sleep) before
#: it calls the server stalled; a server that was itself stalled this long safe-stops the cell
#: when it resumes (its clients gave up on it). ``cell server start --stall-limit`` sets it.
DEFAULT_STALL_LIMIT = 15.0


@dataclass(frozen=True)
class MotionRef:
    """A motion handle on the wire: its id in the server."""

    id: int


def _socket_timeout(fd: int, option: int, seconds: float) -> None:
    limit = struct.pack("ll", int(seconds), int((seconds % 1.0) * 1e6))
    with socket.socket(fileno=os.dup(fd)) as view:
        view.setsockopt(socket.SOL_SOCKET, option, limit)


def receive_timeout(conn: Connection, seconds: float) -> None:
    """Make a read that waits longer than ``seconds`` fail with ``OSError`` (0: wait forever).

    ``Connection.poll`` is not affected: it waits as long as it is told.
    """
    _socket_timeout(conn.fileno(), socket.SO_RCVTIMEO, seconds)


def send_timeout(conn: Connection, seconds: float) -> None:
    """Make a send that cannot proceed for ``seconds`` (the peer reads nothing) fail."""
    _socket_timeout(conn.fileno(), socket.SO_SNDTIMEO, seconds)


def authenticate(sock: socket.socket, authkey: bytes, timeout: float, *,
                 server: bool, read_timeout: float = 0.0) -> Connection:
    """Turn a connected socket into an authenticated :class:`Connection`.

    The server challenges first, then answers the client's challenge; the client the other way
    round. Raises :class:`multiprocessing.AuthenticationError` for a wrong key and
    ``OSError``/``EOFError`` when the peer goes away or stays silent for ``timeout`` seconds;
    the socket is closed then. Afterwards a read that stalls for ``read_timeout`` seconds fails
    (0: reads wait forever).
    """
    conn = Connection(sock.detach())
    try:
        receive_timeout(conn, timeout)
        if server:
            deliver_challenge(conn, authkey)
            answer_challenge(conn, authkey)
        else:
            answer_challenge(conn, authkey)
            deliver_challenge(conn, authkey)
        receive_timeout(conn, read_timeout)
    except BaseException:
        conn.close()
        raise
    return conn


def peer_closed(view: socket.socket) -> bool:
    """Whether the peer of a connection closed its end and sent nothing more (the request just
    read was its last: nobody waits for the answer). ``view`` is a socket object on a duplicate
    of the connection's descriptor; nothing is read from it."""
    try:
        return view.recv(1, socket.MSG_PEEK | socket.MSG_DONTWAIT) == b""
    except BlockingIOError:     # open, nothing waiting: the client waits for its answer
        return False
    except OSError:             # reset: gone
        return True


def socket_view(conn: Connection) -> socket.socket:
    """A socket object on a duplicate of ``conn``'s descriptor (for options and peeking;
    close it when the connection closes)."""
    return socket.socket(fileno=os.dup(conn.fileno()))


def shutdown(conn: Connection) -> None:
    """Shut the connection's socket down: a thread blocked on it wakes up and sees the end.

    Only the thread that owns the connection closes it (two threads closing one descriptor
    could close an unrelated file that reused its number).
    """
    try:
        with socket.socket(fileno=os.dup(conn.fileno())) as view:
            view.shutdown(socket.SHUT_RDWR)
    except OSError:       # closed already, or the peer is gone
        pass
