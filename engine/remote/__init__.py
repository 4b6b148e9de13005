"""The cell over a socket: one process owns the cell, every other process is a client.

A :class:`CellServer` hosts any :class:`~engine.ports.Cell` (the simulation, a hardware adapter
or the fake cell) and lets cell time pass; :class:`RemoteCell` implements the same ports by
asking the server, so the console, behaviour runs and scripts all act on the one cell and see
each other's motions, while the physics runs in the server's process, never in the UI's.

* :mod:`~engine.remote.offer` — what a server offers: an allow-list derived from the port and
  capability Protocols (nothing else of the served cell can be called);
* :mod:`~engine.remote.devices`, :mod:`~engine.remote.client` — the typed client proxies;
* :mod:`~engine.remote.link` — per-thread connections, request ids, time limits;
* :mod:`~engine.remote.push` — subscriptions: the server publishes state, events and store
  changes;
* :mod:`~engine.remote.wire` — the messages and the handshake; :mod:`~engine.remote.info` —
  the workspace's server file and cell owner lock.

Transport: :mod:`multiprocessing.connection` over a Unix socket (mode 0600) with an HMAC
handshake (the key is in the workspace's server file, readable by its owner only). Requests
are pickled; the socket is local to the machine (over SSH the console runs on the cell PC).
"""

from __future__ import annotations

from .client import RemoteCell
from .devices import RemoteClock, RemoteMotion
from .errors import NotOffered, ServerGone, ServerStalled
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
from .offer import CARRIED
from .push import (
    TOPICS,
    EventsUpdate,
    StateUpdate,
    StoreUpdate,
    Subscription,
    Topic,
    Update,
    WristUpdate,
)
from .server import CellServer, ServerMode

__all__ = ["CARRIED", "OWNER_LOCK", "SERVER_FILE", "TOPICS", "CellServer", "EventsUpdate",
           "NotOffered", "RemoteCell", "RemoteClock", "RemoteMotion", "ServerGone",
           "ServerInfo", "ServerMode", "ServerStalled", "StateUpdate", "StoreUpdate",
           "Subscription", "Topic", "Update", "WristUpdate", "connect", "hold_cell",
           "read_info", "remove_info", "socket_address", "write_info"]
