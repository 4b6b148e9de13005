"""The cell server: owns one :class:`~engine.ports.Cell` and serves it to clients.

Threads
-------
* the **ticker** lets cell time pass (mode ``"realtime"``: the cell's clock is advanced by the
  elapsed wall time times ``rate`` every ``period``; a :class:`~engine.clock.WallClock` runs by
  itself), collects device and wrist events into numbered buffers every client reads with its
  own cursor (so two clients both see every event), and calls ``persist`` now and then;
* one **handler** per client connection. Every device call takes the cell lock, so calls from
  all clients and the ticker are serialised: the cell is never used from two threads at once,
  and every interlock of the cell applies to everyone.

In mode ``"lockstep"`` time passes only when a client sleeps on the clock (exactly the
semantics of a local simulated cell: as fast as the computer allows; for headless runs and
tests).

Safety: when the last connection of a client session closes (the client process ended or was
killed), the motions that session started are cancelled, so the arm holds still instead of
finishing a motion nobody supervises. ``stop()`` calls ``cell.safe_stop()``.
"""

from __future__ import annotations

import contextlib
import itertools
import logging
import os
import socket
import threading
import time
from collections import OrderedDict, deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, is_dataclass
from multiprocessing.connection import Connection
from typing import Any, Literal

import numpy as np

from ..clock import WallClock, check_seconds
from ..errors import BadInput, DeviceFault
from ..ports import Cell, Motion, MotionStatus
from .reading import read_cell
from .wire import MotionRef, authenticate

ServerMode = Literal["realtime", "lockstep"]
SERVER_MODES: tuple[ServerMode, ...] = ("realtime", "lockstep")

log = logging.getLogger(__name__)

#: Largest step of cell time the ticker takes at once [s]; a stalled server falls behind real
#: time instead of jumping.
MAX_STEP = 0.25
#: Seconds a client has to complete the connection handshake.
HANDSHAKE_TIMEOUT = 10
#: Events kept for clients that read late.
EVENT_BUFFER = 10_000
#: Finished motions remembered for status reads.
MOTION_BUFFER = 2_000

_PLAIN = (bool, int, float, str, bytes, type(None), np.ndarray, np.generic)


@dataclass
class _Session:
    connections: int = 0
    motions: set[int] = field(default_factory=set)


def _is_plain(value: Any) -> bool:
    """True for data a client gets a copy of (not a device it talks to)."""
    if isinstance(value, _PLAIN) or (is_dataclass(value) and not isinstance(value, type)):
        return True
    if isinstance(value, (list, tuple, set, frozenset)):
        return all(_is_plain(v) for v in value)
    if isinstance(value, Mapping):
        return all(_is_plain(v) for v in value.values())
    return False


class CellServer:
    """Serve ``cell`` on ``address`` (see the module docstring).

    Parameters
    ----------
    cell : Cell
        The cell; after :meth:`start` only the server touches it.
    address : str
        Unix socket path.
    authkey : bytes
        Shared secret of the connection handshake.
    mode : {"realtime", "lockstep"}
    rate : float
        Cell seconds per wall second in real-time mode (1 = real time).
    period : float
        Ticker period [s of wall time].
    persist : callable, optional
        ``persist(cell)`` saves the cell's state; called every ``persist_every`` seconds while
        clients act on the cell, and at :meth:`stop`.
    persist_every : float
        [s] of wall time.
    idle_exit : float, optional
        :meth:`serve_forever` returns (and stops the server) after this many seconds [wall]
        with no client connected; None serves until stopped.
    """

    def __init__(self, cell: Cell, address: str, authkey: bytes, *,
                 mode: ServerMode = "realtime", rate: float = 1.0, period: float = 0.01,
                 persist: Callable[[Cell], None] | None = None,
                 persist_every: float = 5.0, idle_exit: float | None = None) -> None:
        if mode not in SERVER_MODES:
            raise BadInput(f"Expected a server mode in {SERVER_MODES}, got {mode!r}")
        if not (np.isfinite(rate) and rate > 0.0):
            raise BadInput(f"Expected a rate > 0 (cell seconds per second), got {rate!r}")
        self.cell = cell
        self.address = address
        self.mode: ServerMode = mode
        self.rate = float(rate)
        self.period = float(period)
        self.persist = persist
        self.persist_every = float(persist_every)
        self.idle_exit = None if idle_exit is None else float(idle_exit)
        self._idle_since = time.monotonic()
        self._authkey = authkey
        self._lock = threading.RLock()
        self._cond = threading.Condition(self._lock)
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._listener: socket.socket | None = None
        self._objects: dict[str, Any] = {"": cell}
        self._motions: OrderedDict[int, Motion] = OrderedDict()
        self._motion_ids = itertools.count(1)
        self._session_ids = itertools.count(1)
        self._sessions: dict[int, _Session] = {}
        self._events: deque[tuple[int, Any]] = deque(maxlen=EVENT_BUFFER)
        self._wrist: deque[tuple[int, Any]] = deque(maxlen=EVENT_BUFFER)
        self._event_seq = 0
        self._wrist_seq = 0
        self._dirty = False
        self._advances_clock = mode == "realtime" and not isinstance(cell.clock, WallClock)
        self.started_at = 0.0
        self.cell_time_at_start = 0.0
        self.requests = 0

    # -- life cycle -------------------------------------------------------------------------
    def start(self) -> None:
        """Listen and tick in background threads (returns at once)."""
        listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        listener.bind(self.address)
        os.chmod(self.address, 0o600)        # the socket is the owner's only
        listener.listen(16)
        self._listener = listener
        self.started_at = time.monotonic()
        self.cell_time_at_start = float(self.cell.clock.now())
        for target, name in ((self._accept_loop, "cell-server-accept"),
                             (self._tick_loop, "cell-server-ticker")):
            t = threading.Thread(target=target, name=name, daemon=True)
            t.start()
            self._threads.append(t)

    def serve_forever(self) -> None:
        """:meth:`start` and block until :meth:`stop` is called (from a signal handler or
        another thread)."""
        if self._listener is None:
            self.start()
        while not self._stop.wait(0.2):
            if self.idle_for() > (self.idle_exit if self.idle_exit is not None else np.inf):
                log.info("no client for %.0f s: stopping", self.idle_exit)
                break
        self.stop()

    def idle_for(self) -> float:
        """Seconds [wall] since the last client disconnected (0 while one is connected)."""
        with self._lock:
            return 0.0 if self._sessions else time.monotonic() - self._idle_since

    def stop(self) -> None:
        """Stop serving: safe-stop the cell, save its state, close the socket."""
        if self._stop.is_set():
            return
        self._stop.set()
        with self._cond:
            self._cond.notify_all()
            try:
                self.cell.safe_stop()
            except Exception:  # safe_stop never raises by contract; be sure anyway
                log.exception("safe stop at server stop failed")
            self._save()
        if self._listener is not None:
            # wake the accept loop (closing the socket does not interrupt accept()); a bare
            # connect, no handshake, so this never waits on the loop
            with contextlib.suppress(OSError), socket.socket(socket.AF_UNIX) as s:
                s.settimeout(1.0)
                s.connect(self.address)
            self._listener.close()
        for t in self._threads:
            t.join(timeout=2.0)

    @property
    def running(self) -> bool:
        """True between :meth:`start` and :meth:`stop`."""
        return self._listener is not None and not self._stop.is_set()

    def stats(self) -> dict[str, Any]:
        """Mode, rate, uptime, cell time passed, real-time factor achieved, clients."""
        with self._lock:
            up = time.monotonic() - self.started_at if self.started_at else 0.0
            passed = float(self.cell.clock.now()) - self.cell_time_at_start
            return {"mode": self.mode, "rate": self.rate, "uptime": up, "cell_time": passed,
                    "rtf": passed / up if up > 0 else 0.0,
                    "sessions": len(self._sessions), "requests": self.requests,
                    "cell": self.cell.name}

    # -- threads ----------------------------------------------------------------------------
    def _accept_loop(self) -> None:
        assert self._listener is not None
        while not self._stop.is_set():
            try:
                sock, _ = self._listener.accept()
            except OSError as exc:
                if self._stop.is_set():
                    return
                log.warning("accept failed: %r", exc)
                time.sleep(0.05)
                continue
            if self._stop.is_set():
                sock.close()
                return
            t = threading.Thread(target=self._serve, args=(sock,), daemon=True,
                                 name="cell-server-client")
            t.start()

    def _authenticate(self, sock: socket.socket) -> Connection | None:
        """The handshake, in the client's own thread and with a time limit, so a client that
        never answers holds up nobody."""
        try:
            return authenticate(sock, self._authkey, HANDSHAKE_TIMEOUT, server=True)
        except Exception as exc:  # wrong key, a client gone, or the stop() wake-up
            if not self._stop.is_set():
                log.warning("refused a connection: %r", exc)
            return None

    def _tick_loop(self) -> None:
        last = time.monotonic()
        saved = last
        while not self._stop.wait(self.period):
            now = time.monotonic()
            dt = min((now - last) * self.rate, MAX_STEP)
            last = now
            with self._cond:
                try:
                    if self._advances_clock and dt > 0.0:
                        self.cell.clock.sleep(dt)
                    self._collect()
                except Exception:  # a device failed while time passed: keep serving
                    log.exception("cell tick failed")
                self._cond.notify_all()
                if self._dirty and now - saved >= self.persist_every:
                    saved = now
                    self._save()

    def _save(self) -> None:
        if self.persist is None or not self._dirty:
            return
        try:
            self.persist(self.cell)
            self._dirty = False
        except Exception:
            log.exception("saving the cell state failed")

    def _collect(self) -> None:
        for ev in self.cell.drain_events():
            self._event_seq += 1
            self._events.append((self._event_seq, ev))
        for press in self.cell.wrist.poll():
            self._wrist_seq += 1
            self._wrist.append((self._wrist_seq, press))

    # -- one client -------------------------------------------------------------------------
    def _serve(self, sock: socket.socket) -> None:
        conn = self._authenticate(sock)
        if conn is None:
            return
        session: int | None = None
        try:
            while not self._stop.is_set():
                try:
                    op, args = conn.recv()
                except (EOFError, OSError):
                    return
                if op == "open":
                    session = self._open_session(args[0])
                    conn.send(("ok", session))
                    continue
                try:
                    reply = ("ok", self._handle(session, op, args))
                except BaseException as exc:  # the client re-raises it
                    reply = ("err", exc)
                try:
                    conn.send(reply)
                except (OSError, EOFError):
                    return
                except Exception as exc:  # the value or error did not pickle
                    conn.send(("err", DeviceFault(f"the cell server could not send the answer "
                                                  f"to {op} {args[:2]!r}: {exc}")))
        finally:
            conn.close()
            if session is not None:
                self._close_session(session)

    def _open_session(self, wanted: int) -> int:
        with self._lock:
            sid = wanted if wanted in self._sessions else next(self._session_ids)
            s = self._sessions.setdefault(sid, _Session())
            s.connections += 1
            return sid

    def _close_session(self, sid: int) -> None:
        with self._lock:
            s = self._sessions.get(sid)
            if s is None:
                return
            s.connections -= 1
            if s.connections > 0:
                return
            del self._sessions[sid]
            if not self._sessions:
                self._idle_since = time.monotonic()
            for mid in s.motions:
                m = self._motions.get(mid)
                if m is not None and m.status is MotionStatus.RUNNING:
                    log.warning("client session %d ended; cancelling its motion %d", sid, mid)
                    m.cancel()

    def _resolve(self, path: str) -> Any:
        obj = self._objects.get(path)
        if obj is not None:
            return obj
        parent_path, _, name = path.rpartition("/")
        parent = self._resolve(parent_path)
        obj = parent[name] if isinstance(parent, Mapping) else getattr(parent, name)
        if not _is_plain(obj) and not callable(obj):
            self._objects[path] = obj
        return obj

    def _handle(self, session: int | None, op: str, args: tuple[Any, ...]) -> Any:
        self.requests += 1
        if op == "sleep":
            return self._sleep(float(args[0]))
        with self._lock:
            if op == "call":
                path, method, a, kw = args
                fn = getattr(self._resolve(path), method)
                self._dirty = True
                return self._wrap(session, fn(*a, **kw))
            if op == "now":
                return float(self.cell.clock.now())
            if op == "motion":
                m = self._motion(args[0])
                return (m.status, m.error, float(m.progress))
            if op == "cancel":
                self._motion(args[0]).cancel()
                return None
            if op == "read":
                return read_cell(self.cell)
            if op == "events":
                self._collect()
                buf = self._events if args[0] == "device" else self._wrist
                since = int(args[1])
                seq = self._event_seq if args[0] == "device" else self._wrist_seq
                return [e for s, e in buf if s > since], seq
            if op == "get":
                return self._describe(args[0])
            if op == "hello":
                self._collect()
                return {"name": self.cell.name, "mode": self.mode, "rate": self.rate,
                        "event_seq": self._event_seq, "wrist_seq": self._wrist_seq,
                        "hexapods": sorted(self.cell.hexapods)}
            if op == "stats":
                return self.stats()
        raise BadInput(f"the cell server does not know the request {op!r}")

    def _describe(self, path: str) -> tuple[Any, ...]:
        obj = self._resolve(path)
        if callable(obj):
            return ("method",)
        if _is_plain(obj):
            return ("value", obj)
        if isinstance(obj, Mapping):
            return ("mapping", sorted(obj))
        return ("object",)

    def _wrap(self, session: int | None, value: Any) -> Any:
        if isinstance(value, Motion) and not is_dataclass(value):
            mid = next(self._motion_ids)
            self._motions[mid] = value
            while len(self._motions) > MOTION_BUFFER:
                self._motions.popitem(last=False)
            if session is not None and session in self._sessions:
                self._sessions[session].motions.add(mid)
            return MotionRef(mid)
        return value

    def _motion(self, mid: int) -> Motion:
        m = self._motions.get(int(mid))
        if m is None:
            raise BadInput(f"the cell server has no motion {mid} (too old?)")
        return m

    def _sleep(self, seconds: float) -> None:
        """Let ``seconds`` of cell time pass for the asking client."""
        seconds = check_seconds(seconds)
        with self._cond:
            if self.mode == "lockstep":
                if isinstance(self.cell.clock, WallClock):
                    self._cond.wait(seconds)
                else:
                    self.cell.clock.sleep(seconds)
                    self._cond.notify_all()
                return None
            target = float(self.cell.clock.now()) + seconds
            while not self._stop.is_set():
                left = target - float(self.cell.clock.now())
                if left <= 0.0:
                    return None
                self._cond.wait(min(0.05, left / self.rate + 0.001))
        return None
