"""Where a workspace's cell server listens, and who owns the workspace's cell.

* ``<workspace>/cell_server.json`` (mode 0600): pid, socket, key, mode, stall limit and start
  time of the running server, written by the server once it listens and removed when it stops.
  The socket is in the user's private runtime folder (:mod:`engine.remote.runtime`).
* ``<workspace>/cell.owner.lock``: held (``filelock``) by the one process that owns the cell
  of the workspace — the server, or a command that simulates the cell in its own process. A
  second owner is refused with :class:`~engine.errors.CellBusy` naming the holder, so two
  processes never move two copies of one cell and overwrite each other's saved state.
"""

from __future__ import annotations

import hashlib
import json
import os
import secrets
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from filelock import FileLock, Timeout

from ..errors import CellBusy
from ..provenance import pid_alive
from .client import RemoteCell
from .errors import ServerGone, ServerStalled
from .runtime import runtime_folder
from .wire import DEFAULT_STALL_LIMIT

SERVER_FILE = "cell_server.json"
OWNER_LOCK = "cell.owner.lock"
OWNER_FILE = "cell.owner.json"


@dataclass(frozen=True)
class ServerInfo:
    """A running cell server.

    Attributes
    ----------
    pid : int
    address : str
        Unix socket path.
    authkey : str
        Hex handshake key.
    mode : str
        ``realtime`` or ``lockstep``.
    rate : float
        Cell seconds per wall second (real-time mode).
    label : str
        What cell it serves (e.g. ``simulated cell``).
    started_at : float
        UNIX time.
    stall_limit : float
        [s] its clients wait for an answer before they call it stalled.
    """

    pid: int
    address: str
    authkey: str
    mode: str
    rate: float
    label: str
    started_at: float
    stall_limit: float = DEFAULT_STALL_LIMIT

    def to_dict(self, secret: bool = False) -> dict[str, Any]:
        """JSON form (without the key unless ``secret``)."""
        d = asdict(self)
        if not secret:
            d.pop("authkey")
        return d


def socket_address(root: Path) -> str:
    """The workspace's Unix socket path, in the user's private runtime folder (made when
    missing; :class:`~engine.remote.errors.UnsafePath` when it is not the user's own). Short:
    socket paths are limited to 107 bytes, workspace paths are not."""
    digest = hashlib.sha1(str(Path(root).resolve()).encode()).hexdigest()[:16]
    return str(runtime_folder() / f"cell-{digest}.sock")


def new_authkey() -> str:
    """A fresh random handshake key (hex)."""
    return secrets.token_hex(16)


def write_info(root: Path, info: ServerInfo) -> Path:
    """Write the server file atomically, readable by its owner only."""
    path = Path(root) / SERVER_FILE
    tmp = path.with_suffix(".json.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        json.dump(info.to_dict(secret=True), f)
    os.replace(tmp, path)
    return path


def read_info(root: Path) -> ServerInfo | None:
    """The server file's content (None when there is none or it does not parse)."""
    path = Path(root) / SERVER_FILE
    try:
        d = json.loads(path.read_text(encoding="utf-8"))
        return ServerInfo(**d)
    except (OSError, ValueError, TypeError):
        return None


def remove_info(root: Path, pid: int | None = None) -> None:
    """Remove the server file (only if it names ``pid``, when given)."""
    info = read_info(root)
    if info is not None and pid is not None and info.pid != pid:
        return
    (Path(root) / SERVER_FILE).unlink(missing_ok=True)


def process_state(pid: int) -> str:
    """``"stopped"`` (by a signal: SIGSTOP, a debugger), ``"running"``, ``"gone"``, or ``""``
    when this system cannot tell (no ``/proc``)."""
    if not pid_alive(pid):
        return "gone"
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii") as f:
            code = f.read().rsplit(")", 1)[-1].split()[0]
    except (OSError, IndexError):
        return ""
    return "stopped" if code in ("T", "t") else "running"


def stalled_message(root: Path, info: ServerInfo, waited: float) -> str:
    """One line: the workspace's server lives but does not answer, and what to do."""
    how = (f"its process is stopped by a signal (`kill -CONT {info.pid}` resumes it)"
           if process_state(info.pid) == "stopped" else "its process is busy or starved")
    return (f"the cell server (pid {info.pid}) of {root} did not answer within {waited:.0f} s: "
            f"it is stalled, {how}; wait for it, or stop it with `cell server stop`")


def connect(root: Path, timeout: float = 5.0) -> RemoteCell | None:
    """A client of the workspace's running cell server (its requests wait for the server's
    stall limit), or None when none runs.

    Raises
    ------
    ServerStalled
        The server file names a live process that does not answer within ``timeout`` s.
    """
    info = read_info(root)
    if info is None:
        return None
    try:
        return RemoteCell(info.address, bytes.fromhex(info.authkey), connect_timeout=timeout,
                          answer_timeout=info.stall_limit)
    except ServerStalled:
        if pid_alive(info.pid):
            raise ServerStalled(stalled_message(root, info, timeout)) from None
        return None
    except ServerGone:
        return None


def _holder(root: Path) -> str:
    try:
        d = json.loads((Path(root) / OWNER_FILE).read_text(encoding="utf-8"))
        return f"{d.get('what', 'a process')} (pid {d.get('pid', '?')})"
    except (OSError, ValueError):
        return "another process"


def hold_cell(root: Path, what: str) -> FileLock:
    """Become the owner of the workspace's cell; returns the held lock (release it, or let
    the process end). Raises :class:`~engine.errors.CellBusy` naming the current owner."""
    root = Path(root)
    lock = FileLock(str(root / OWNER_LOCK), timeout=0)
    try:
        lock.acquire()
    except Timeout:
        holder = _holder(root)
        raise CellBusy(f"the cell of {root} is in use by {holder}; stop it first (a cell "
                       "server: `cell server stop`) or wait for it to finish") from None
    tmp = root / (OWNER_FILE + ".tmp")
    tmp.write_text(json.dumps({"pid": os.getpid(), "what": what, "since": time.time()}),
                   encoding="utf-8")
    os.replace(tmp, root / OWNER_FILE)
    return lock
