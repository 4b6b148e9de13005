"""The workspace's cell server as a process: run it, start it detached, ask it, stop it.

The server process owns the cell (and the workspace's ``cell.owner.lock``); it is started by
the console when none runs (detached: a new session, so closing the console or losing the SSH
connection does not stop it, nor the runs that use it), or by ``cell server start``. It saves
the cell's state every few seconds while clients act on it and when it stops (SIGTERM or
SIGINT: ``cell server stop``); at stop it safe-stops the cell.

Which cell it serves is the composition root's choice (:mod:`console.composition.server`);
this module knows only the ports and :mod:`engine.remote`.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from types import FrameType
from typing import Any

from engine.capabilities import Closeable, Persistable
from engine.errors import CellBusy, DeviceFault
from engine.ports import Cell
from engine.provenance import pid_alive
from engine.remote import (
    CellServer,
    RemoteCell,
    ServerInfo,
    ServerMode,
    ServerStalled,
    connect,
    read_info,
    remove_info,
    socket_address,
    write_info,
)
from engine.remote.info import new_authkey, process_state
from engine.remote.runtime import check_socket_path
from engine.remote.wire import DEFAULT_STALL_LIMIT

RUN_CLI = "from console.cli import main; main()"
#: Log of the detached server, inside the workspace.
SERVER_LOG = Path("logs") / "cell-server.log"
#: Seconds the console waits for a server it started (first use builds the workspace).
START_TIMEOUT = 120.0
#: A server the console started stops after this long [s] without any client (no console,
#: no run); the next console starts it again from the saved state.
CONSOLE_IDLE_EXIT = 900.0
#: Seconds `cell server status` and `stop` wait for the server to answer.
STATUS_TIMEOUT = 2.0


def run_server(cell: Cell, root: Path, *, label: str, mode: ServerMode = "realtime",
               rate: float = 1.0, idle_exit: float | None = None,
               persist: Callable[[Persistable], object] | None = None,
               store_stamp: Callable[[], object] | None = None,
               ready: Callable[[ServerInfo], object] | None = None,
               on_store_change: Callable[[CellServer], None] | None = None,
               stall_limit: float = DEFAULT_STALL_LIMIT) -> None:
    """Serve ``cell`` for the workspace ``root`` until SIGTERM/SIGINT, or until no client was
    connected for ``idle_exit`` seconds (blocks); then close the cell.

    ``persist(cell)`` saves a :class:`~engine.capabilities.Persistable` cell's state (every
    few seconds while clients act on it, and at stop); ``store_stamp()`` is the workspace
    store's change stamp, whose changes the server pushes to its subscribers; ``ready(info)``
    is called once the server listens; ``on_store_change(server)`` after the store changed
    (e.g. to build the cell on a newly accepted layout, :meth:`CellServer.replace_cell`);
    ``stall_limit`` [s] is how long clients wait for an answer (and a stall of the server this
    long safe-stops the cell when it resumes).
    """
    address = socket_address(root)
    check_socket_path(Path(address))        # never remove another user's file
    Path(address).unlink(missing_ok=True)   # we own the cell: an old socket is stale
    key = new_authkey()

    def save(c: Cell) -> None:
        if persist is not None and isinstance(c, Persistable):
            persist(c)

    server = CellServer(cell, address, bytes.fromhex(key), mode=mode, rate=rate,
                        persist=save, idle_exit=idle_exit, store_stamp=store_stamp,
                        on_store_change=on_store_change, stall_limit=stall_limit)

    def stop(signum: int, frame: FrameType | None) -> None:
        server.stop()

    previous = {s: signal.signal(s, stop) for s in (signal.SIGTERM, signal.SIGINT)}
    try:
        server.start()
        info = ServerInfo(os.getpid(), address, key, mode, rate, label, time.time(),
                          stall_limit)
        write_info(root, info)
        print(f"cell server pid {info.pid} serving {cell.name} on {address} ({mode}, rate "
              f"{rate:g}, stall limit {stall_limit:g} s)", flush=True)
        if ready is not None:
            ready(info)
        server.serve_forever()
    finally:
        server.stop()
        remove_info(root, os.getpid())
        Path(address).unlink(missing_ok=True)
        if isinstance(server.cell, Closeable):   # the cell served last (a layout rebuilds it)
            server.cell.close()
        for s, h in previous.items():
            signal.signal(s, h)
        print(f"cell server pid {os.getpid()} stopped; state saved", flush=True)


def start_server(root: Path, *, mode: ServerMode = "realtime", rate: float = 1.0,
                 idle_exit: float | None = CONSOLE_IDLE_EXIT,
                 timeout: float = START_TIMEOUT,
                 stall_limit: float = DEFAULT_STALL_LIMIT) -> RemoteCell:
    """A client of the workspace's cell server, starting a detached one when none runs.

    Raises :class:`~engine.errors.CellBusy` when another process owns the cell,
    :class:`~engine.remote.ServerStalled` when the workspace's server lives but does not answer
    and :class:`~engine.errors.DeviceFault` when the server did not come up (with its last log
    line).
    """
    remote = connect(root)
    if remote is not None:
        return remote
    log = root / SERVER_LOG
    log.parent.mkdir(parents=True, exist_ok=True)
    cmd = [sys.executable, "-c", RUN_CLI, "server", "start", "--foreground", "--home",
           str(root), "--mode", mode, "--rate", repr(rate),
           "--idle-exit", repr(0.0 if idle_exit is None else idle_exit),
           "--stall-limit", repr(stall_limit)]
    with log.open("a", encoding="utf-8") as out:
        proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=out,
                                stderr=subprocess.STDOUT, start_new_session=True,
                                cwd=str(root))
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        remote = connect(root)
        if remote is not None:
            return remote
        if proc.poll() is not None:
            last = _last_line(log)
            if "in use by" in last:
                raise CellBusy(last.removeprefix("error: "))
            raise DeviceFault(f"the cell server did not start: {last} (log {log})")
        time.sleep(0.1)
    proc.terminate()
    raise DeviceFault(f"the cell server did not answer within {timeout:.0f} s (log {log})")


def _last_line(path: Path) -> str:
    try:
        lines = [ln for ln in path.read_text(encoding="utf-8").splitlines() if ln.strip()]
    except OSError:
        return "no log"
    return lines[-1] if lines else "no output"


def server_status(root: Path) -> dict[str, Any]:
    """``{"running": bool, "stalled": bool, ...}``: pid, socket, mode, rate, uptime, cell time,
    the real-time factor achieved and the stalls it noticed when it answers; pid, process state
    and ``reason`` when it lives but does not answer (``stalled``)."""
    info = read_info(root)
    try:
        remote = connect(root, timeout=STATUS_TIMEOUT)
        if remote is not None:
            try:
                stats = remote.server_stats()
            finally:
                remote.close()
    except ServerStalled as exc:
        if info is None:
            raise
        return {"running": True, "stalled": True, "home": str(root), **info.to_dict(),
                "process": process_state(info.pid), "reason": str(exc)}
    if remote is None or info is None:
        return {"running": False, "stalled": False, "home": str(root)}
    return {"running": True, "stalled": False, "home": str(root), **info.to_dict(), **stats}


def stop_server(root: Path, timeout: float = 20.0) -> dict[str, Any]:
    """Stop the workspace's server (SIGTERM; it safe-stops the cell and saves its state).

    A stalled server is stopped too: SIGTERM, then SIGCONT for a process stopped by a signal,
    so that it resumes only to stop (its cell safe-stopped, its state saved).
    """
    info = read_info(root)
    try:
        remote = connect(root, timeout=STATUS_TIMEOUT)
    except ServerStalled:
        remote = None
        if info is None or not pid_alive(info.pid):
            raise
    else:
        if info is None or remote is None:
            if info is not None and not pid_alive(info.pid):
                remove_info(root, info.pid)     # stale; never a file this user cannot read
            return {"stopped": False, "reason": "no cell server runs for this workspace"}
        remote.close()
    os.kill(info.pid, signal.SIGTERM)
    if remote is None:
        os.kill(info.pid, signal.SIGCONT)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if read_info(root) is None:
            return {"stopped": True, "pid": info.pid}
        time.sleep(0.1)
    raise DeviceFault(f"the cell server (pid {info.pid}) did not stop within {timeout:.0f} s")
