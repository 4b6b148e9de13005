"""The cell server: owns one :class:`~engine.ports.Cell` and serves it to clients.

What a client can call is an allow-list derived from the port and capability Protocols
(:class:`~engine.remote.offer.MethodTable`); nothing else of the served cell is reachable.

Threads
-------
* the **ticker** lets cell time pass (mode ``"realtime"``: the cell's clock is advanced by the
  elapsed wall time times ``rate`` every ``period``; a :class:`~engine.clock.WallClock` runs by
  itself), collects device and wrist events into numbered buffers every client session reads
  with its own cursor (so two clients both see every event), publishes changes to subscribers
  (:mod:`engine.remote.push`), polls the store's change stamp, calls ``persist`` now and then,
  and notices when the process was stalled (stopped by a signal, starved: the ticker did not
  run for over :data:`STALL_GAP`; waiting for the cell lock does not count);
* the **watcher** (when the server has an ``on_store_change``) calls it after the store
  changed and at least once a second, outside the cell lock: e.g. to build the cell anew on a
  newly accepted fixture layout (:meth:`CellServer.replace_cell` swaps the served cell under
  the cell lock while no client motion runs);
* one **handler** per client connection. Every device call takes the cell lock, so calls from
  all clients and the ticker are serialised: the cell is never used from two threads at once,
  and every interlock of the cell applies to everyone.

In mode ``"lockstep"`` time passes only when a client sleeps on the clock (exactly the
semantics of a local simulated cell: as fast as the computer allows; for headless runs and
tests).

Run variation (:class:`~engine.capabilities.Reseedable`): ``reseed`` draws a run's tolerances
and places the housing anew, so the server refuses it (:class:`~engine.errors.CellBusy`, one
line) while a motion another client started is running — the rule :meth:`CellServer.
replace_cell` applies before it re-places the cell, narrowed to the other clients: a single
client reseeds exactly as it would the cell in its own process, which refuses nothing. (Two
runs never overlap: a run's seed is applied after the workspace's run lock was checked,
:func:`engine.operations.runs.run_here`.)

Safety: when the last connection of a client session closes (the client process ended or was
killed, or it gave up on a stalled server), the motions that session started are cancelled, so
the arm holds still instead of finishing a motion nobody supervises. A server that was itself
stalled for ``stall_limit`` seconds or more (the time its clients wait for an answer: they gave
up on it, and a controller that stopped answering must not be trusted to go on with the
motions it was commanded) safe-stops the cell when it resumes, before cell time moves on.
``stop()`` calls ``cell.safe_stop()``.
"""

from __future__ import annotations

import contextlib
import logging
import os
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from multiprocessing.connection import Connection
from typing import Any, Literal

import numpy as np

from ..capabilities import Reseedable, check_seed
from ..clock import WallClock, check_seconds
from ..errors import BadInput, CellBusy, DeviceFault
from ..events import DeviceEvent, WristEvent
from ..ports import Cell
from .errors import NotOffered, ServerGone
from .offer import ROOT, MethodTable
from .push import (
    EventsUpdate,
    Publisher,
    StateUpdate,
    StoreUpdate,
    WristUpdate,
    check_topics,
    stream,
)
from .sessions import EventLog, Session, Sessions
from .wire import (
    DEFAULT_STALL_LIMIT,
    NO_ID,
    OPS,
    WIRE_VERSION,
    authenticate,
    peer_closed,
    send_timeout,
    shutdown,
    socket_view,
)

ServerMode = Literal["realtime", "lockstep"]
SERVER_MODES: tuple[ServerMode, ...] = ("realtime", "lockstep")

log = logging.getLogger(__name__)

#: Largest step of cell time the ticker takes at once [s]; a stalled server falls behind real
#: time instead of jumping.
MAX_STEP = 0.25
#: A ticker period longer than this [s of wall time] counts as a stall of the server.
STALL_GAP = 1.0
#: Seconds a client has to complete the connection handshake.
HANDSHAKE_TIMEOUT = 10
#: Seconds a send to a subscriber that reads nothing may block before it is dropped.
SUBSCRIBER_SEND_TIMEOUT = 5.0


@dataclass
class _Stalls:
    count: int = 0
    longest: float = 0.0         # [s]
    last_at: float = 0.0         # time.monotonic() when the last one ended
    last: float = 0.0            # [s] how long the last one was
    safe_stops: int = 0          # stalls of stall_limit or more, after which the cell stopped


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
    store_stamp : callable, optional
        ``store_stamp()`` returns a cheap change stamp of the workspace's store (e.g.
        :meth:`engine.store.Database.change_stamp`); polled every ``store_every`` seconds, a
        new value is published to the ``"store"`` subscribers.
    store_every : float
        [s] of wall time.
    on_store_change : callable, optional
        ``on_store_change(server)``, called from a thread of its own (never under the cell
        lock) when the store's change stamp moved, and at least every ``watch_every`` seconds:
        e.g. to build the cell on a newly accepted layout (:meth:`replace_cell`).
    watch_every : float
        [s] of wall time.
    stall_limit : float
        [s] of wall time its clients wait for an answer (the server file tells them); after a
        stall of the server this long the cell is safe-stopped when it resumes.
    """

    def __init__(self, cell: Cell, address: str, authkey: bytes, *,
                 mode: ServerMode = "realtime", rate: float = 1.0, period: float = 0.01,
                 persist: Callable[[Cell], None] | None = None,
                 persist_every: float = 5.0, idle_exit: float | None = None,
                 store_stamp: Callable[[], object] | None = None,
                 store_every: float = 0.1,
                 on_store_change: Callable[[CellServer], None] | None = None,
                 watch_every: float = 1.0, stall_limit: float = DEFAULT_STALL_LIMIT) -> None:
        if mode not in SERVER_MODES:
            raise BadInput(f"Expected a server mode in {SERVER_MODES}, got {mode!r}")
        if not (np.isfinite(rate) and rate > 0.0):
            raise BadInput(f"Expected a rate > 0 (cell seconds per second), got {rate!r}")
        if not (np.isfinite(stall_limit) and stall_limit > 0.0):
            raise BadInput(f"Expected a stall limit > 0 s, got {stall_limit!r}")
        self.cell = cell
        self.address = address
        self.mode: ServerMode = mode
        self.rate = float(rate)
        self.period = float(period)
        self.persist = persist
        self.persist_every = float(persist_every)
        self.idle_exit = None if idle_exit is None else float(idle_exit)
        self.store_stamp = store_stamp
        self.store_every = float(store_every)
        self.on_store_change = on_store_change
        self.watch_every = float(watch_every)
        self.stall_limit = float(stall_limit)
        self._store_moved = threading.Event()
        self._idle_since = time.monotonic()
        self._authkey = authkey
        self._lock = threading.RLock()
        self._cond = threading.Condition(self._lock)
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._listener: socket.socket | None = None
        self._open: set[Connection] = set()
        self._serve_cell(cell)
        self.publisher = Publisher()
        self._sessions = Sessions()
        self._events: EventLog[DeviceEvent] = EventLog()
        self._wrist: EventLog[WristEvent] = EventLog()
        self._stamp: object = None
        self._stalls = _Stalls()
        self._dirty = False
        self.started_at = 0.0
        self.cell_time_at_start = 0.0
        self.requests = 0
        self.refused = 0
        self.undelivered = 0
        self.dropped = 0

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
        self._stamp = self._read_stamp()
        loops = [(self._accept_loop, "cell-server-accept"), (self._tick_loop, "cell-server-ticker")]
        if self.on_store_change is not None:
            loops.append((self._watch_loop, "cell-server-watch"))
        for target, name in loops:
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
        """Seconds [wall] since the last client disconnected (0 while one is connected or
        subscribed)."""
        with self._lock:
            busy = self._sessions or len(self.publisher)
            return 0.0 if busy else time.monotonic() - self._idle_since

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
        with self._lock:            # clients see the end at once, not at their next request
            for conn in self._open:
                shutdown(conn)      # their handler threads close them
        for t in self._threads:
            t.join(timeout=2.0)

    @property
    def running(self) -> bool:
        """True between :meth:`start` and :meth:`stop`."""
        return self._listener is not None and not self._stop.is_set()

    def stats(self) -> dict[str, Any]:
        """Mode, rate, uptime, cell time passed, real-time factor achieved, clients, and the
        stalls the server noticed (``stalls``, ``longest_stall`` [s], ``last_stall`` [s],
        ``last_stall_ago`` [s], ``stall_safe_stops``: stalls of ``stall_limit`` or more after
        which the cell was safe-stopped), ``undelivered`` (answers whose client had stopped
        waiting) and ``dropped`` (requests whose client had gone before they were read)."""
        with self._lock:
            now = time.monotonic()
            up = now - self.started_at if self.started_at else 0.0
            passed = float(self.cell.clock.now()) - self.cell_time_at_start
            st = self._stalls
            return {"mode": self.mode, "rate": self.rate, "uptime": up, "cell_time": passed,
                    "rtf": passed / up if up > 0 else 0.0,
                    "sessions": len(self._sessions), "subscribers": len(self.publisher),
                    "requests": self.requests, "refused": self.refused,
                    "stalls": st.count, "longest_stall": st.longest,
                    "last_stall": st.last if st.count else None,
                    "last_stall_ago": now - st.last_at if st.count else None,
                    "stall_limit": self.stall_limit, "stall_safe_stops": st.safe_stops,
                    "undelivered": self.undelivered, "dropped": self.dropped,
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
        saved = stamped = last
        waited = 0.0        # [s] the last pass waited for the cell lock (that is no stall)
        while not self._stop.wait(self.period):
            now = time.monotonic()
            gap = now - last
            dt = min(gap * self.rate, MAX_STEP)
            last = now
            asked = time.monotonic()
            with self._cond:
                stalled, waited = gap - waited, time.monotonic() - asked
                if stalled > STALL_GAP:
                    self._note_stall(stalled, now)
                try:
                    if self._advances_clock and dt > 0.0:
                        self.cell.clock.sleep(dt)
                    self._collect()
                    if self.publisher.state_due(now):
                        self.publisher.offer_state(self._read_cell(), now)
                except Exception:  # a device failed while time passed: keep serving
                    log.exception("cell tick failed")
                self._cond.notify_all()
                if self._dirty and now - saved >= self.persist_every:
                    saved = now
                    self._save()
            if self.store_stamp is not None and now - stamped >= self.store_every:
                stamped = now
                stamp = self._read_stamp()
                if stamp != self._stamp:
                    self._stamp = stamp
                    self.publisher.publish(StoreUpdate(stamp))
                    self._store_moved.set()

    def _watch_loop(self) -> None:
        assert self.on_store_change is not None
        while not self._stop.is_set():
            self._store_moved.wait(self.watch_every)
            self._store_moved.clear()
            if self._stop.is_set():
                return
            try:
                self.on_store_change(self)
            except Exception:  # the watcher's business; keep serving
                log.exception("reacting to a store change failed")

    # -- the served cell --------------------------------------------------------------------
    def _serve_cell(self, cell: Cell) -> None:
        """Make ``cell`` the served one: its method table, reader and clock handling."""
        self.cell = cell
        own: dict[tuple[str, str], Callable[..., Any]] = {
            (ROOT, "drain_events"): self._drain_events, ("wrist", "poll"): self._poll_wrist}
        if isinstance(cell, Reseedable):
            own[(ROOT, "reseed")] = self._reseed
        self.table = MethodTable(cell, own)
        self._read_cell = self.table.lookup(ROOT, "read").fn
        self._advances_clock = self.mode == "realtime" and not isinstance(cell.clock, WallClock)

    def replace_cell(self, build: Callable[[Cell], Cell]) -> bool:
        """Serve ``build(old)`` instead of the current cell (e.g. built on a newly accepted
        fixture layout), unless a motion some client started is running: then nothing
        changes and the answer is False.

        Runs under the cell lock, so no client call and no tick sees a half-built cell;
        clients keep their sessions and device paths (the new cell has the same devices and
        capabilities). ``build`` saves and closes the old cell and returns the new one; when it
        raises, the old cell must still be usable and is served on.
        """
        with self._cond:
            if self._stop.is_set() or self._sessions.any_running():
                return False
            new = build(self.cell)
            self._serve_cell(new)
            self._dirty = False
            self._cond.notify_all()
        log.info("now serving %s, built anew", new.name)
        return True

    def _note_stall(self, gap: float, now: float) -> None:
        """Count a stall of ``gap`` seconds; one of :attr:`stall_limit` or more safe-stops the
        cell (under the cell lock, before cell time moves on)."""
        st = self._stalls
        st.count += 1
        st.longest = max(st.longest, gap)
        st.last_at, st.last = now, gap
        if gap < self.stall_limit:
            log.warning("the cell server was stalled for %.1f s (stopped or starved); cell "
                        "time fell behind real time", gap)
            return
        st.safe_stops += 1
        log.warning("the cell server was stalled for %.1f s, longer than its stall limit "
                    "%.0f s (its clients gave up waiting): safe-stopping the cell", gap,
                    self.stall_limit)
        try:
            self.cell.safe_stop()
        except Exception:  # safe_stop never raises by contract; be sure anyway
            log.exception("safe stop after a stall failed")

    def _read_stamp(self) -> object:
        if self.store_stamp is None:
            return None
        try:
            return self.store_stamp()
        except Exception:
            log.exception("reading the store's change stamp failed")
            return self._stamp

    def _save(self) -> None:
        if self.persist is None or not self._dirty:
            return
        try:
            self.persist(self.cell)
            self._dirty = False
        except Exception:
            log.exception("saving the cell state failed")

    def _collect(self) -> None:
        events = self.cell.drain_events()
        self._events.extend(events)
        presses = self.cell.wrist.poll()
        self._wrist.extend(presses)
        if events:
            self.publisher.publish(EventsUpdate(tuple(events)))
        if presses:
            self.publisher.publish(WristUpdate(tuple(presses)))

    # -- one client -------------------------------------------------------------------------
    def _serve(self, sock: socket.socket) -> None:
        conn = self._authenticate(sock)
        if conn is None:
            return
        with self._lock:
            if self._stop.is_set():
                conn.close()
                return
            self._open.add(conn)
        session: int | None = None
        view = socket_view(conn)
        try:
            while not self._stop.is_set():
                try:
                    request = conn.recv()
                except (EOFError, OSError):
                    return
                except Exception as exc:  # a message that does not unpickle
                    request = (NO_ID, "", exc)
                try:
                    rid, op, args = request
                    if not (isinstance(rid, int) and isinstance(args, tuple)):
                        raise ValueError
                except (TypeError, ValueError):
                    rid, op, args = NO_ID, "", ()
                if op == "subscribe":
                    self._subscribe(conn, rid, args)
                    return
                if peer_closed(view):       # its client gave up waiting (a stalled server)
                    with self._lock:
                        self.dropped += 1
                    log.warning("dropped request %r (%s) of a client that had gone", rid, op)
                    return
                try:
                    if op == "open":
                        session = self._open_session(args[0])
                        reply: tuple[Any, ...] = (rid, "ok", session)
                    else:
                        reply = (rid, "ok", self._handle(session, op, args))
                except BaseException as exc:  # the client re-raises it
                    reply = (rid, "err", exc)
                try:
                    conn.send(reply)
                except (OSError, EOFError):    # the client stopped waiting (or died)
                    with self._lock:
                        self.undelivered += 1
                    return
                except Exception as exc:  # the value or error did not pickle
                    with contextlib.suppress(OSError, EOFError):
                        conn.send((rid, "err", DeviceFault(
                            f"the cell server could not send the answer to {op} "
                            f"{args[:2]!r}: {exc}")))
        finally:
            view.close()
            with self._lock:
                self._open.discard(conn)
                conn.close()
            if session is not None:
                self._close_session(session)

    def _subscribe(self, conn: Connection, rid: int, args: tuple[Any, ...]) -> None:
        try:
            topics = check_topics(args[0] if args else ())
        except BadInput as exc:
            with contextlib.suppress(OSError, EOFError):
                conn.send((rid, "err", exc))
            return
        with self._cond:
            sub = self.publisher.add(topics)
            try:
                if "state" in topics:
                    sub.put(StateUpdate(self._read_cell()))
            except Exception as exc:  # a device read failed: the subscriber is told
                self.publisher.remove(sub)
                with contextlib.suppress(OSError, EOFError):
                    conn.send((rid, "err", exc))
                return
            if "store" in topics and self.store_stamp is not None:
                sub.put(StoreUpdate(self._stamp))
        try:
            send_timeout(conn, SUBSCRIBER_SEND_TIMEOUT)
            conn.send((rid, "ok", topics))
            stream(conn, sub, self._stop.is_set)
        except (OSError, EOFError):
            pass
        finally:
            self.publisher.remove(sub)
            with self._lock:
                if not self._sessions and not len(self.publisher):
                    self._idle_since = time.monotonic()

    def _open_session(self, wanted: int) -> int:
        with self._lock:
            return self._sessions.join(int(wanted), self._events.seq, self._wrist.seq)

    def _close_session(self, sid: int) -> None:
        with self._lock:
            if self._sessions.leave(sid) and not self._sessions and not len(self.publisher):
                self._idle_since = time.monotonic()

    def _handle(self, session: int | None, op: str, args: tuple[Any, ...]) -> Any:
        self.requests += 1
        if op == "call":
            try:
                path, method, a, kw = args
                if not (isinstance(a, tuple | list) and isinstance(kw, dict)):
                    raise ValueError
            except (TypeError, ValueError):
                self.refused += 1
                raise NotOffered("Expected a call (path, method, args, kwargs), got "
                                 f"{args!r:.200}") from None
            return self._call(session, path, method, tuple(a), kw)
        if op == "sleep":
            return self._sleep(float(args[0]))
        with self._lock:
            if op == "now":
                return float(self.cell.clock.now())
            if op == "motion":
                m = self._sessions.motion(args[0])
                return (m.status, m.error, float(m.progress))
            if op == "cancel":
                self._sessions.motion(args[0]).cancel()
                return None
            if op == "hello":
                return {"version": WIRE_VERSION, "name": self.cell.name, "mode": self.mode,
                        "rate": self.rate, "capabilities": self.table.capabilities,
                        "offers": self.table.offers(), "attributes": self.table.attributes()}
            if op == "stats":
                return self.stats()
        self.refused += 1
        raise NotOffered(f"the cell server does not know the request {op!r}; it knows: "
                         f"{', '.join(OPS)}")

    def _call(self, session: int | None, path: str, method: str, args: tuple[Any, ...],
              kwargs: dict[str, Any]) -> Any:
        try:
            entry = self.table.lookup(path, method)
            self.table.check_arguments(path, method, entry, args, kwargs)
        except NotOffered:
            self.refused += 1
            raise
        with self._lock:
            if self._stop.is_set():     # the cell was safe-stopped: nothing may move it now
                raise ServerGone("the cell server is stopping; the cell is safe-stopped")
            self._dirty = True
            if entry.per_session:
                return entry.fn(self._session(session), *args, **kwargs)
            value = entry.fn(*args, **kwargs)
            return self._sessions.keep(session, value) if entry.motion else value

    def _session(self, sid: int | None) -> Session:
        s = self._sessions.get(sid)
        if s is None:
            raise NotOffered("open a session (request 'open') before reading events or "
                             "reseeding: they are per client")
        return s

    def _drain_events(self, session: Session) -> list[DeviceEvent]:
        """``Cell.drain_events`` for one client session: the events since its last call."""
        self._collect()
        out = self._events.since(session.event_seq)
        session.event_seq = self._events.seq
        return out

    def _poll_wrist(self, session: Session) -> list[WristEvent]:
        """``WristInputs.poll`` for one client session."""
        self._collect()
        out = self._wrist.since(session.wrist_seq)
        session.wrist_seq = self._wrist.seq
        return out

    def _reseed(self, session: Session, seed: int) -> None:
        """``Reseedable.reseed`` for one client session: refused while a motion another client
        started is running (see the module docstring)."""
        seed = check_seed(seed)
        others = self._sessions.running_of_others(session)
        if others:
            raise CellBusy(f"cell busy: another client of the cell server is moving the cell "
                           f"({others} motion(s) running); a run's tolerances are drawn, and "
                           "the housing placed anew, only while no other client moves it: wait "
                           "until it stands still (a run: `cell runs ls` shows it)")
        cell = self.cell
        assert isinstance(cell, Reseedable)     # offered only then (_serve_cell)
        cell.reseed(seed)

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
