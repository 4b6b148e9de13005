"""The connection handshake shared by the cell server and its clients.

The HMAC challenge of :mod:`multiprocessing.connection` (what ``Listener``/``Client`` do), run
on a plain Unix socket with a kernel receive timeout (``SO_RCVTIMEO``) for the handshake only,
so neither side waits forever on a peer that never answers.
"""

from __future__ import annotations

import os
import socket
import struct
from dataclasses import dataclass
from multiprocessing.connection import Connection, answer_challenge, deliver_challenge


@dataclass(frozen=True)
class MotionRef:
    """A motion handle on the wire: its id in the server."""

    id: int


def _receive_timeout(fd: int, seconds: float) -> None:
    """Set the socket's receive timeout (0: block without limit)."""
    limit = struct.pack("ll", int(seconds), int((seconds % 1.0) * 1e6))
    with socket.socket(fileno=os.dup(fd)) as view:
        view.setsockopt(socket.SOL_SOCKET, socket.SO_RCVTIMEO, limit)


def authenticate(sock: socket.socket, authkey: bytes, timeout: float, *,
                 server: bool) -> Connection:
    """Turn a connected socket into an authenticated :class:`Connection`.

    The server challenges first, then answers the client's challenge; the client the other way
    round. Raises :class:`multiprocessing.AuthenticationError` for a wrong key and
    ``OSError``/``EOFError`` when the peer goes away or stays silent for ``timeout`` seconds;
    the socket is closed then.
    """
    conn = Connection(sock.detach())
    try:
        _receive_timeout(conn.fileno(), timeout)
        if server:
            deliver_challenge(conn, authkey)
            answer_challenge(conn, authkey)
        else:
            answer_challenge(conn, authkey)
            deliver_challenge(conn, authkey)
        _receive_timeout(conn.fileno(), 0.0)   # requests have their own time limits
    except BaseException:
        conn.close()
        raise
    return conn
