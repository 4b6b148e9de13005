"""A :class:`~engine.ports.Cell` that lives in another process (see :mod:`engine.remote`).

Every attribute of the served cell is reachable by name: ``remote.arm.state()`` sends one
request and returns the server's :class:`~engine.ports.ArmState`; device errors raised in the
server are raised here (the same classes, the same messages); a :class:`~engine.ports.Motion`
comes back as a :class:`RemoteMotion` whose ``status`` is read from the server.

Each thread of the client gets its own connection (one request at a time per connection), so a
thread waiting on the clock never holds up another one reading the arm.
"""

from __future__ import annotations

import contextlib
import socket
import threading
from collections.abc import Callable, Mapping
from multiprocessing import AuthenticationError
from multiprocessing.connection import Connection
from typing import Any

from ..clock import check_seconds
from ..errors import DeviceError, DeviceFault
from ..events import DeviceEvent, WristEvent
from ..ports import Component, MotionStatus
from .reading import CellReading
from .wire import MotionRef, authenticate

#: Seconds a request may take beyond the cell time it asks to wait for.
ANSWER_TIMEOUT = 60.0


class ServerGone(DeviceFault):
    """The connection to the cell server broke (the server stopped or crashed)."""


class RemoteMotion:
    """A motion running in the server (:class:`~engine.ports.Motion`)."""

    def __init__(self, cell: RemoteCell, mid: int) -> None:
        self._cell = cell
        self.id = mid

    def _read(self) -> tuple[MotionStatus, DeviceError | None, float]:
        status, error, progress = self._cell._request("motion", self.id)
        return MotionStatus(status), error, float(progress)

    @property
    def status(self) -> MotionStatus:
        return self._read()[0]

    @property
    def error(self) -> DeviceError | None:
        return self._read()[1]

    @property
    def progress(self) -> float:
        return self._read()[2]

    def cancel(self) -> None:
        self._cell._request("cancel", self.id)

    def __repr__(self) -> str:
        return f"RemoteMotion({self.id})"


class RemoteClock:
    """The server's cell clock; ``sleep`` returns once that much cell time has passed there.

    ``realtime`` is True when the server lets time pass by itself (the console must then not
    advance it).
    """

    def __init__(self, cell: RemoteCell, realtime: bool) -> None:
        self._cell = cell
        self.realtime = realtime

    def now(self) -> float:
        return float(self._cell._request("now"))

    def sleep(self, seconds: float) -> None:
        value = check_seconds(seconds)
        self._cell._request("sleep", value, wait=value)


class RemoteObject:
    """A device (or any object) of the served cell, reached by its ``path``."""

    def __init__(self, cell: RemoteCell, path: str) -> None:
        self._cell = cell
        self._path = path
        self._members: dict[str, Any] = {}

    def __getattr__(self, name: str) -> Any:
        if name.startswith("_"):
            raise AttributeError(name)
        return self._cell._attribute(self, name)

    def __repr__(self) -> str:
        return f"RemoteObject({self._path or 'cell'!r})"


class _RemoteWrist(RemoteObject):
    """The wrist inputs; ``poll`` reads from the server's event buffer with this client's
    cursor, so several clients each see every press."""

    def __init__(self, cell: RemoteCell, path: str, seq: int) -> None:
        super().__init__(cell, path)
        self._seq = seq

    def poll(self) -> list[WristEvent]:
        events, self._seq = self._cell._request("events", "wrist", self._seq)
        return list(events)


class RemoteCell:
    """Client of a :class:`~engine.remote.CellServer` (implements :class:`~engine.ports.Cell`).

    Parameters
    ----------
    address : str
        The server's Unix socket.
    authkey : bytes
        The handshake key.
    connect_timeout : float
        [s] to wait for the first connection.
    """

    def __init__(self, address: str, authkey: bytes, *, connect_timeout: float = 5.0) -> None:
        self.address = address
        self._authkey = authkey
        self._local = threading.local()
        self._conns: list[Connection] = []
        self._conns_lock = threading.Lock()
        self._session = 0
        self._closed = False
        self._connect_timeout = connect_timeout
        self.rate = 1.0
        hello = self._request("hello")
        self._name = str(hello["name"])
        self.mode = str(hello["mode"])
        self.rate = float(hello["rate"])
        self._event_seq = int(hello["event_seq"])
        self._root = RemoteObject(self, "")
        self._clock = RemoteClock(self, self.mode == "realtime")
        self._devices = {n: RemoteObject(self, n) for n in
                         ("arm", "tool_changer", "gripper", "screwdriver", "rail", "table",
                          "frames")}
        self._wrist = _RemoteWrist(self, "wrist", int(hello["wrist_seq"]))
        self._hexapods = {n: RemoteObject(self, f"hexapods/{n}") for n in hello["hexapods"]}

    # -- the port ---------------------------------------------------------------------------
    @property
    def name(self) -> str:
        return self._name

    @property
    def clock(self) -> RemoteClock:
        return self._clock

    @property
    def arm(self) -> Any:
        return self._devices["arm"]

    @property
    def tool_changer(self) -> Any:
        return self._devices["tool_changer"]

    @property
    def gripper(self) -> Any:
        return self._devices["gripper"]

    @property
    def screwdriver(self) -> Any:
        return self._devices["screwdriver"]

    @property
    def rail(self) -> Any:
        return self._devices["rail"]

    @property
    def table(self) -> Any:
        return self._devices["table"]

    @property
    def frames(self) -> Any:
        return self._devices["frames"]

    @property
    def wrist(self) -> Any:
        return self._wrist

    @property
    def hexapods(self) -> Mapping[str, Any]:
        return self._hexapods

    def components(self) -> list[Component]:
        return list(self._call("", "components"))

    def drain_events(self) -> list[DeviceEvent]:
        """Device events since this client's last call (every client sees every event)."""
        events, self._event_seq = self._request("events", "device", self._event_seq)
        return list(events)

    def safe_stop(self) -> None:
        """Safe-stop the served cell; never raises (a broken link is logged by the caller's
        next request)."""
        with contextlib.suppress(DeviceError):
            self._call("", "safe_stop")

    def status(self) -> dict[str, Any]:
        return dict(self._call("", "status"))

    def inject_fault(self, kind: Any, device: str = "", *, count: int = 1) -> None:
        self._call("", "inject_fault", kind, device, count=count)

    def read(self) -> CellReading:
        """Every device state in one request (:func:`engine.remote.read_cell`)."""
        reading: CellReading = self._request("read")
        return reading

    def server_stats(self) -> dict[str, Any]:
        """Mode, rate, uptime, real-time factor and clients of the server."""
        return dict(self._request("stats"))

    def __getattr__(self, name: str) -> Any:
        """Members the served cell has beyond the port (e.g. a simulation's ``snapshot``)."""
        if name.startswith("_"):
            raise AttributeError(name)
        root = self.__dict__.get("_root")
        if root is None:
            raise AttributeError(name)
        return self._attribute(root, name)

    def close(self) -> None:
        """Close this client's connections (the server and the cell keep running)."""
        self._closed = True
        with self._conns_lock:
            conns, self._conns = self._conns, []
        for c in conns:
            c.close()

    def __enter__(self) -> RemoteCell:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"RemoteCell({self.address!r})"

    # -- transport --------------------------------------------------------------------------
    def _connection(self) -> Connection:
        conn: Connection | None = getattr(self._local, "conn", None)
        if conn is not None:
            return conn
        if self._closed:
            raise ServerGone("this connection to the cell server was closed")
        try:
            conn = _handshake(self.address, self._authkey, self._connect_timeout)
            conn.send(("open", (self._session,)))
            if not conn.poll(self._connect_timeout):
                conn.close()
                raise ServerGone(f"the cell server at {self.address} did not answer within "
                                 f"{self._connect_timeout:.0f} s")
            _, sid = conn.recv()
        except AuthenticationError:
            raise ServerGone(f"the cell server at {self.address} refused this client (wrong "
                             "key: is the server file stale? `cell server status`)") from None
        except (OSError, EOFError) as exc:
            raise ServerGone(f"cannot reach the cell server at {self.address} ({exc}); start "
                             "it with `cell server start`") from None
        self._session = int(sid)
        with self._conns_lock:
            self._conns.append(conn)
        self._local.conn = conn
        return conn

    def _request(self, op: str, *args: Any, wait: float = 0.0) -> Any:
        conn = self._connection()
        try:
            conn.send((op, args))
            budget = ANSWER_TIMEOUT + wait / self.rate
            if not conn.poll(budget):
                raise ServerGone(f"the cell server did not answer {op} within {budget:.0f} s")
            status, value = conn.recv()
        except (OSError, EOFError) as exc:
            self._local.conn = None
            raise ServerGone(f"lost the connection to the cell server ({exc or 'closed'}); "
                             "the server keeps the cell safe; reconnect when it is back") from None
        if status == "err":
            raise value
        if isinstance(value, MotionRef):
            return RemoteMotion(self, value.id)
        return value

    def _call(self, path: str, method: str, *args: Any, **kwargs: Any) -> Any:
        return self._request("call", path, method, args, kwargs)

    def _attribute(self, owner: RemoteObject, name: str) -> Any:
        """``owner.name``: a method, a device or a mapping of devices (asked once, then
        remembered), or a plain value (asked every time: it may change)."""
        member = owner._members.get(name)
        if member is not None:
            return member
        path = f"{owner._path}/{name}" if owner._path else name
        kind = self._request("get", path)
        if kind[0] == "value":
            return kind[1]
        if kind[0] == "method":
            member = _method(self, owner._path, name)
        elif kind[0] == "mapping":
            member = {k: RemoteObject(self, f"{path}/{k}") for k in kind[1]}
        else:
            member = RemoteObject(self, path)
        owner._members[name] = member
        return member


def _handshake(address: str, authkey: bytes, timeout: float) -> Connection:
    """Connect and authenticate like :func:`multiprocessing.connection.Client`, but give up
    after ``timeout`` seconds when the server does not answer."""
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        sock.settimeout(timeout)
        sock.connect(address)
        sock.settimeout(None)
    except BaseException:
        sock.close()
        raise
    return authenticate(sock, authkey, timeout, server=False)


def _method(cell: RemoteCell, path: str, name: str) -> Callable[..., Any]:
    def call(*args: Any, **kwargs: Any) -> Any:
        return cell._call(path, name, *args, **kwargs)

    call.__name__ = name
    return call
