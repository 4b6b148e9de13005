"""The cell over a socket: one process owns the cell, every other process is a client.

A :class:`CellServer` hosts any :class:`~engine.ports.Cell` (the simulation, a hardware adapter
or the fake cell) and lets cell time pass; :class:`RemoteCell` implements the same ports by
asking the server, so the console, behaviour runs and scripts all act on the one cell and see
each other's motions, while the physics runs in the server's process, never in the UI's.

Transport: :mod:`multiprocessing.connection` over a Unix socket with an HMAC handshake (the
key is in the workspace's server file, readable by its owner only). Requests are pickled; the
socket is local to the machine (over SSH the console runs on the cell PC).
"""

from __future__ import annotations

from .client import RemoteCell, RemoteClock, RemoteMotion
from .info import (
    OWNER_LOCK,
    SERVER_FILE,
    ServerInfo,
    connect,
    hold_cell,
    read_info,
    remove_info,
    socket_address,
    write_info,
)
from .reading import CellReading, read_cell
from .server import CellServer, ServerMode

__all__ = ["OWNER_LOCK", "SERVER_FILE", "CellReading", "CellServer", "RemoteCell", "RemoteClock",
           "RemoteMotion", "ServerInfo", "ServerMode", "connect", "hold_cell", "read_cell",
           "read_info", "remove_info", "socket_address", "write_info"]
