"""The console's link to the cell: one thread owns the :class:`~engine.ports.Cell`.

For the simulated cell that cell is a :class:`~engine.remote.RemoteCell`: the physics runs in
the cell server's process and lets time pass there; this thread only reads and commands it.

Device calls never run on the UI's event loop. The driver thread

* executes commands submitted from the UI (:meth:`CellDriver.submit`, returns a
  :class:`concurrent.futures.Future`), one at a time, in order;
* lets cell time pass: a simulated clock (:class:`~engine.clock.ManualClock`, the simulation's
  physics clock) is advanced by ``period`` every tick so the cell moves in real time; a wall
  clock (hardware) runs by itself;
* spreads keyboard guiding over a few ticks (a *jog*: a press moves by the step size within
  ``jog_ticks`` ticks, like a hand pushing the arm, so a recorded demonstration has velocities);
* samples the arm while a recording runs;
* publishes a :class:`CellSnapshot` and the wrist and device events through the ``on_tick``
  callback (the app posts it as a message; ``post_message`` is thread-safe).

A served cell (:class:`~engine.remote.RemoteCell`) *pushes* its changes
(:mod:`engine.remote.push`): the driver subscribes to the server's state, device events, wrist
events and store changes, and publishes each as it comes, whoever made the change (this
console, another console, ``cell run``, a safe stop, a fault); its ticks then only let time pass,
guide, record, read ``status()`` and look once a :attr:`CellDriver.quiet_period` (the cell
clock shown). A local cell, or a served one whose subscription broke, is read every tick.
Store changes go to ``on_store(stamp)``.
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass, field, replace
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from engine.capabilities import FreeRunningClock
from engine.clock import WallClock
from engine.errors import DeviceError
from engine.events import DeviceEvent, WristEvent
from engine.operations.wrist import leds_from_devices
from engine.ports import Cell
from engine.reading import CellReading, read_cell
from engine.remote.client import RemoteCell, ServerGone
from engine.remote.push import (
    EventsUpdate,
    StateUpdate,
    StoreUpdate,
    Subscription,
    Update,
    WristUpdate,
)

FloatArray = NDArray[np.float64]
T = TypeVar("T")


@dataclass(frozen=True)
class CellSnapshot:
    """What the console shows of the cell at one instant (plain values, safe to share).

    Attributes
    ----------
    time : float
        Cell clock [s].
    q : ndarray, shape (n_joints,)
        Joint positions [rad].
    tool_pose : ndarray, shape (7,)
        Flange pose ``[x, y, z, qw, qx, qy, qz]`` in the world frame [m].
    gravity_compensation, moving : bool
    protective_stop : str
    locked, air : bool
        Tool changer latch and air.
    attached : str
        Coupled tool or part ("" when nothing).
    rail_position : float
        [m].
    rail_brakes : bool
    table_index : int or None
    table_angle : float
        [rad].
    plungers : bool
    hexapod_brakes : dict of str to bool
    leds : dict of str to bool
        Wrist LEDs.
    recording : bool
        A recording is running.
    n_samples : int
        Samples recorded so far.
    status : dict
        ``cell.status()`` (JSON), refreshed about once a second.
    """

    time: float
    q: FloatArray
    tool_pose: FloatArray
    gravity_compensation: bool
    moving: bool
    protective_stop: str
    locked: bool
    air: bool
    attached: str
    rail_position: float
    rail_brakes: bool
    table_index: int | None
    table_angle: float
    plungers: bool
    hexapod_brakes: dict[str, bool]
    leds: dict[str, bool]
    recording: bool = False
    n_samples: int = 0
    status: dict[str, Any] = field(default_factory=dict)

    def key(self) -> tuple[Any, ...]:
        """Everything shown except the clock, to skip publishing unchanged snapshots."""
        return (tuple(np.round(self.q, 6)), tuple(np.round(self.tool_pose, 6)),
                self.gravity_compensation, self.moving, self.protective_stop, self.locked,
                self.air, self.attached, round(self.rail_position, 6), self.rail_brakes,
                self.table_index, round(self.table_angle, 6), self.plungers,
                tuple(sorted(self.hexapod_brakes.items())), tuple(sorted(self.leds.items())),
                self.recording, self.n_samples // 25)

    def cell_state(self) -> dict[str, Any]:
        """Cell configuration for a skill's provenance (``Provenance.cell_state`` keys)."""
        return {"tool": self.attached, "rail_position": round(self.rail_position, 6),
                "table_index": self.table_index,
                "hexapods": {k: {"brakes_engaged": v} for k, v in self.hexapod_brakes.items()}}


def snapshot_from_cell(cell: Cell, *, recording: bool = False, n_samples: int = 0,
                       status: dict[str, Any] | None = None) -> CellSnapshot:
    """Read every device once into a :class:`CellSnapshot` (one request for a served cell)."""
    return snapshot_from_reading(read_cell(cell), recording=recording, n_samples=n_samples,
                                 status=status)


def snapshot_from_reading(r: CellReading, *, recording: bool = False, n_samples: int = 0,
                          status: dict[str, Any] | None = None) -> CellSnapshot:
    """A :class:`CellSnapshot` of one reading. The LEDs of switch 1, switch 2 and button B
    show the devices they drive (:func:`engine.operations.wrist.leds_from_devices`), so the
    wrist panel agrees with the robot panel whoever changed the devices."""
    arm, tc, rail, table = r.arm, r.tool_changer, r.rail, r.table
    leds: dict[str, bool] = dict(r.leds)
    for which, on in leds_from_devices(arm.gravity_compensation, tc.locked, tc.air).items():
        leds[which] = on
    return CellSnapshot(
        time=float(r.time), q=np.array(arm.q, dtype=float),
        tool_pose=np.array(arm.tool_pose, dtype=float),
        gravity_compensation=bool(arm.gravity_compensation), moving=bool(arm.moving),
        protective_stop=str(arm.protective_stop), locked=bool(tc.locked), air=bool(tc.air),
        attached=str(tc.attached), rail_position=float(rail.position),
        rail_brakes=bool(rail.brakes_engaged), table_index=table.index,
        table_angle=float(table.angle), plungers=bool(table.plungers_engaged),
        hexapod_brakes={n: bool(h.brakes_engaged) for n, h in r.hexapods.items()},
        leds=leds, recording=recording, n_samples=n_samples, status=dict(status or {}))


@dataclass
class Recording:
    """Samples of the arm taken every tick while recording (driver thread only)."""

    t: list[float] = field(default_factory=list)
    q: list[FloatArray] = field(default_factory=list)
    tool_pose: list[FloatArray] = field(default_factory=list)

    def add(self, time_s: float, q: FloatArray, tool_pose: FloatArray) -> None:
        """Append one sample (skips a sample with a time stamp that does not increase)."""
        if self.t and time_s <= self.t[-1]:
            return
        self.t.append(time_s)
        self.q.append(q.copy())
        self.tool_pose.append(tool_pose.copy())


TickCallback = Callable[[CellSnapshot, list[WristEvent], list[DeviceEvent]], None]
StoreCallback = Callable[[Any], None]
#: Topics a driver subscribes to on a served cell.
PUSH_TOPICS = ("state", "events", "wrist", "store")


@dataclass
class _Jog:
    kind: str          # "joint" or "cartesian"
    step: FloatArray
    ticks_left: int


class CellDriver:
    """Owns the cell in a background thread (see the module docstring).

    Parameters
    ----------
    cell : Cell
        The cell; after :meth:`start` only the driver thread touches it.
    on_tick : callable, optional
        ``on_tick(snapshot, wrist_events, device_events)`` from the driver thread every tick.
    period : float
        Tick period [s] of wall time (and of cell time for simulated clocks).
    jog_ticks : int
        Ticks over which one guiding press is spread.
    status_every : int
        Ticks between two ``cell.status()`` reads.
    quiet_period : float
        An unchanged snapshot is published again only after this many seconds (an idle cell
        costs the UI nothing).
    on_store : callable, optional
        ``on_store(stamp)`` from the subscription's thread when a served cell's server
        pushes a store change.
    """

    def __init__(self, cell: Cell, on_tick: TickCallback | None = None, *,
                 period: float = 0.04, jog_ticks: int = 5, status_every: int = 25,
                 quiet_period: float = 1.0, on_store: StoreCallback | None = None) -> None:
        self.cell = cell
        self.on_tick = on_tick
        self.on_store = on_store
        self._push: Subscription | None = None
        self._skip_backlog = False
        self._publish_lock = threading.Lock()
        self.period = float(period)
        self.jog_ticks = int(jog_ticks)
        self.status_every = int(status_every)
        self._commands: queue.SimpleQueue[tuple[Callable[[Cell], Any], Future[Any]] | None] = \
            queue.SimpleQueue()
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._jogs: list[_Jog] = []
        self._recording: Recording | None = None
        self._status: dict[str, Any] = {}
        self._tick = 0
        self.latest: CellSnapshot | None = None
        self.quiet_period = float(quiet_period)
        self._posted_key: tuple[Any, ...] | None = None
        self._posted_at = 0.0
        # A wall clock (hardware) and a served cell's clock (the server lets time pass) run by
        # themselves; a local simulated clock is advanced here, in real time.
        #: Why the link to a served cell broke ("" while it works).
        self.lost = ""
        clock = cell.clock
        self.simulated_clock = not (isinstance(clock, WallClock)
                                    or (isinstance(clock, FreeRunningClock) and clock.realtime))

    # -- life cycle -------------------------------------------------------------------------
    def start(self) -> None:
        """Start the driver thread (idempotent)."""
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="cell-driver", daemon=True)
            self._thread.start()

    def stop(self, timeout: float = 2.0) -> None:
        """Stop the thread after the command in progress."""
        push, self._push = self._push, None
        if push is not None:
            push.close(timeout=0.5)
        self._stop.set()
        self._commands.put(None)
        if self._thread is not None:
            self._thread.join(timeout)
            self._thread = None

    @property
    def pushed(self) -> bool:
        """True while the served cell pushes its changes (state, events, store)."""
        push = self._push
        return push is not None and push.active

    def _subscribe(self) -> None:
        """Subscribe to a served cell's changes (a cell that cannot push is read every tick)."""
        cell = self.cell
        if not isinstance(cell, RemoteCell):
            return
        try:
            self._push = cell.subscribe(self._on_update, PUSH_TOPICS, on_lost=self._on_lost)
        except (ServerGone, DeviceError, OSError) as exc:
            self._push = None
            self._publish(None, [], [DeviceEvent(
                time=0.0, device="console", kind="push_refused", level="warning",
                message=f"the cell server does not push its changes ({exc}); reading it "
                        "every tick instead")])

    def _on_lost(self, reason: str) -> None:
        """The push stream ended: read the cell every tick again (which notices a server
        that is gone). The events this client's session buffered meanwhile came by push
        already: they are skipped, never shown or applied twice (a wrist press!)."""
        self._skip_backlog = True
        self._push = None

    def _on_update(self, update: Update) -> None:
        """One pushed change (from the subscription's thread)."""
        if isinstance(update, StateUpdate):
            rec = self._recording
            self._publish(snapshot_from_reading(update.reading, recording=rec is not None,
                                                n_samples=0 if rec is None else len(rec.t),
                                                status=self._status), [], [])
        elif isinstance(update, EventsUpdate):
            self._publish(None, [], list(update.events))
        elif isinstance(update, WristUpdate):
            self._publish(None, list(update.events), [])
        elif isinstance(update, StoreUpdate) and self.on_store is not None:
            self.on_store(update.stamp)

    def _publish(self, snap: CellSnapshot | None, wrist: list[WristEvent],
                 events: list[DeviceEvent], *, force: bool = False) -> None:
        """Give ``on_tick`` a new snapshot (None: the latest) and events; an unchanged
        snapshot without events is given again only after :attr:`quiet_period` s."""
        with self._publish_lock:
            if snap is not None:
                self.latest = snap
            snap = self.latest
            if snap is None or self.on_tick is None:
                return
            now = time.monotonic()
            key = snap.key()
            if force or wrist or events or key != self._posted_key \
                    or now - self._posted_at >= self.quiet_period:
                self._posted_key, self._posted_at = key, now
                self.on_tick(snap, wrist, events)

    # -- commands ---------------------------------------------------------------------------
    def submit(self, fn: Callable[[Cell], T]) -> Future[T]:
        """Run ``fn(cell)`` on the driver thread; the future holds its result or exception."""
        fut: Future[T] = Future()
        self._commands.put((fn, fut))
        return fut

    def jog(self, kind: str, delta: FloatArray) -> Future[None]:
        """Guide by ``delta`` (joint: (n_joints,) rad; cartesian: (6,) m and rad) spread over
        ``jog_ticks`` ticks. The future fails at once with the interlock when guiding is refused
        (gravity compensation off)."""
        step = np.asarray(delta, dtype=float) / self.jog_ticks

        def start(cell: Cell) -> None:
            self._guide(kind, step)
            self._jogs.append(_Jog(kind, step, self.jog_ticks - 1))

        return self.submit(start)

    def start_recording(self) -> Future[None]:
        """Begin sampling the arm every tick."""
        def start(cell: Cell) -> None:
            self._recording = Recording()
            arm = cell.arm.state()
            self._recording.add(cell.clock.now(), np.asarray(arm.q, float),
                                np.asarray(arm.tool_pose, float))

        return self.submit(start)

    def stop_recording(self) -> Future[Recording | None]:
        """End the recording; the future holds its samples (None when none was running)."""
        def stop(cell: Cell) -> Recording | None:
            rec, self._recording = self._recording, None
            if rec is not None:
                arm = cell.arm.state()
                now = cell.clock.now()
                if not rec.t or now - rec.t[-1] >= 1e-3:
                    # the state at the stop, unless the last sample already is (a sample a
                    # nanosecond after the last one gives the fit a step of infinite speed)
                    rec.add(now, np.asarray(arm.q, float), np.asarray(arm.tool_pose, float))
            return rec

        return self.submit(stop)

    # -- thread -----------------------------------------------------------------------------
    def _guide(self, kind: str, step: FloatArray) -> None:
        if kind == "joint":
            self.cell.arm.guide_joint(step)
        else:
            self.cell.arm.guide_cartesian(step)

    def _run(self) -> None:
        self._subscribe()
        next_tick = time.monotonic()
        while not self._stop.is_set():
            timeout = max(0.0, next_tick - time.monotonic())
            try:
                item = self._commands.get(timeout=timeout)
            except queue.Empty:
                item = None
                self._do_tick()
                next_tick = max(next_tick + self.period, time.monotonic())
                continue
            if item is None:
                continue
            fn, fut = item
            if fut.set_running_or_notify_cancel():
                try:
                    fut.set_result(fn(self.cell))
                except BaseException as exc:  # delivered to the caller through the future
                    fut.set_exception(exc)
            if time.monotonic() >= next_tick:
                self._do_tick()
                next_tick = max(next_tick + self.period, time.monotonic())

    def _do_tick(self) -> None:
        if self.lost:           # the link is gone: the app reconnects with a fresh driver
            return
        cell = self.cell
        self._tick += 1
        wrist: list[WristEvent] = []
        events: list[DeviceEvent] = []
        pushed = self.pushed
        try:
            if self.simulated_clock:
                cell.clock.sleep(self.period)
            for jog in list(self._jogs):
                try:
                    self._guide(jog.kind, jog.step)
                except DeviceError:
                    jog.ticks_left = 0
                jog.ticks_left -= 1
                if jog.ticks_left <= 0:
                    self._jogs.remove(jog)
            if self._tick % self.status_every == 1:
                self._status = cell.status()
            rec = self._recording
            if pushed:
                self._pushed_tick(cell, rec)
                return
            if self._skip_backlog:
                self._skip_backlog = False
                cell.wrist.poll()
                cell.drain_events()
            wrist = list(cell.wrist.poll())
            events = list(cell.drain_events())
            snap = snapshot_from_cell(cell, recording=rec is not None,
                                      n_samples=0 if rec is None else len(rec.t),
                                      status=self._status)
            if rec is not None:
                rec.add(snap.time, snap.q, snap.tool_pose)
        except ServerGone as exc:  # the cell server went away: say so once
            self.lost = str(exc)
            events.append(DeviceEvent(time=0.0, device="console", kind="link_lost",
                                      message=f"lost the cell: {exc}", level="error"))
            self._publish(None, wrist, events, force=True)
            return
        except Exception as exc:  # a device read failed: report it, keep the link alive
            events.append(DeviceEvent(time=0.0, device="console", kind="read_failed",
                                      message=f"reading the cell failed: {exc}",
                                      level="error"))
            self._publish(None, wrist, events, force=True)
            return
        self._publish(snap, wrist, events)

    def _pushed_tick(self, cell: Cell, rec: Recording | None) -> None:
        """A tick while the server pushes: every change came by push already, so the cell is
        read only to sample a recording and once a quiet period (the clock shown)."""
        latest = self.latest
        if rec is not None or latest is None \
                or time.monotonic() - self._posted_at >= self.quiet_period:
            snap = snapshot_from_cell(cell, recording=rec is not None,
                                      n_samples=0 if rec is None else len(rec.t),
                                      status=self._status)
            if rec is not None:
                rec.add(snap.time, snap.q, snap.tool_pose)
            self._publish(snap, [], [])
        elif latest.recording:          # the recording ended since
            self._publish(replace(latest, recording=False, n_samples=0), [], [])
