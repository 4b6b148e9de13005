"""Where a workspace's cell server listens, and who owns the workspace's cell.

* ``<workspace>/cell_server.json`` (mode 0600): pid, socket, key, mode and start time of the
  running server, written by the server once it listens and removed when it stops.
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
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from filelock import FileLock, Timeout

from ..errors import CellBusy
from .client import RemoteCell
from .errors import ServerGone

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
    """

    pid: int
    address: str
    authkey: str
    mode: str
    rate: float
    label: str
    started_at: float

    def to_dict(self, secret: bool = False) -> dict[str, Any]:
        """JSON form (without the key unless ``secret``)."""
        d = asdict(self)
        if not secret:
            d.pop("authkey")
        return d


def socket_address(root: Path) -> str:
    """A short Unix socket path for the workspace (socket paths are limited to 107 bytes,
    workspace paths are not)."""
    digest = hashlib.sha1(str(Path(root).resolve()).encode()).hexdigest()[:16]
    uid = os.getuid() if hasattr(os, "getuid") else 0
    return str(Path(tempfile.gettempdir()) / f"adaptive-cell-{uid}-{digest}.sock")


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


def connect(root: Path, timeout: float = 5.0) -> RemoteCell | None:
    """A client of the workspace's running cell server, or None when none answers."""
    info = read_info(root)
    if info is None:
        return None
    try:
        return RemoteCell(info.address, bytes.fromhex(info.authkey), connect_timeout=timeout)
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
