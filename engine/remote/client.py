"""A :class:`~engine.ports.Cell` that lives in another process (see :mod:`engine.remote`).

:class:`RemoteCell` has the typed properties and methods of the ``Cell`` port and its devices
are the typed proxies of :mod:`engine.remote.devices`; ``remote.arm.state()`` sends one request
and returns the server's :class:`~engine.ports.ArmState`.

Optional capabilities: the server's hello names the capabilities of the served cell (those of
:data:`engine.remote.offer.CARRIED` it implements); the client's class is built from one typed
mixin per capability, so ``isinstance(remote, Renderer)`` is True exactly when the served cell
renders. Every client is a :class:`~engine.capabilities.CellReader` (one request reads the whole
cell), :class:`~engine.capabilities.Closeable` (closing closes its connections, not the
cell) and :class:`~engine.capabilities.LinkedCell` (how long its requests wait unanswered).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from ..capabilities import FloatArray, HexapodRoutes, SeatReading, check_seed
from ..errors import DeviceError
from ..events import DeviceEvent
from ..ports import Component, FaultKind
from ..reading import CellReading
from .devices import (
    RemoteArm,
    RemoteClock,
    RemoteFrames,
    RemoteGripper,
    RemoteHexapod,
    RemoteRail,
    RemoteScrewdriver,
    RemoteTable,
    RemoteToolChanger,
    RemoteWrist,
)
from .errors import ServerGone
from .link import ANSWER_TIMEOUT, Link
from .offer import ROOT
from .push import TOPICS, Subscription, Update
from .wire import WIRE_VERSION

if TYPE_CHECKING:
    from ..capabilities import (
        CellReader,
        Closeable,
        FaultInjector,
        HexapodPlanner,
        LinkedCell,
        MeasuringStation,
        Persistable,
        Renderer,
        Reseedable,
    )
    from ..ports import Cell

__all__ = ["MIXINS", "RemoteCell", "RemoteFaultInjector", "RemoteHexapodPlanner",
           "RemoteMeasuringStation", "RemotePersistable", "RemoteRenderer", "RemoteReseedable",
           "ServerGone"]


class _OnTheCell:
    """Calls of the served cell's own methods (path ``""``)."""

    _link: Link

    def _root(self, method: str, *args: Any, **kwargs: Any) -> Any:
        return self._link.call(ROOT, method, args, kwargs)


class RemoteFaultInjector(_OnTheCell):
    """:class:`~engine.capabilities.FaultInjector` of a served cell that takes faults."""

    def inject_fault(self, kind: FaultKind, device: str = "", *, count: int = 1) -> None:
        self._root("inject_fault", kind, device, count=count)


class RemoteRenderer(_OnTheCell):
    """:class:`~engine.capabilities.Renderer` of a served cell that draws itself (the server
    writes the file: give an absolute path)."""

    def snapshot(self, path: str | Path, width: int = 320,
                 height: int = 240) -> dict[str, float]:
        return dict(self._root("snapshot", path, width, height))


class RemotePersistable(_OnTheCell):
    """:class:`~engine.capabilities.Persistable` of a served cell whose state can be saved."""

    def sim_state(self) -> dict[str, Any]:
        return dict(self._root("sim_state"))

    def restore(self, state: dict[str, Any]) -> None:
        self._root("restore", state)


class RemoteHexapodPlanner(_OnTheCell):
    """:class:`~engine.capabilities.HexapodPlanner` of a served cell that plans its hexapods
    (the server plans from its plates; the routes come back as arrays)."""

    def layout_poses(self) -> dict[str, dict[str, FloatArray]]:
        return dict(self._root("layout_poses"))

    def set_workpiece(self, name: str) -> None:
        self._root("set_workpiece", name)

    def plan_hexapods(self, goal: str, solution: Path | None = None) -> HexapodRoutes:
        routes = self._root("plan_hexapods", goal, solution)
        assert isinstance(routes, HexapodRoutes)
        return routes

    def plan_document(self, start: str, goal: str) -> dict[str, Any]:
        return dict(self._root("plan_document", start, goal))

    def plan_plate(self, hexapod: str, goal: ArrayLike) -> HexapodRoutes:
        routes = self._root("plan_plate", hexapod, np.asarray(goal, dtype=np.float64).tolist())
        assert isinstance(routes, HexapodRoutes)
        return routes


class RemoteReseedable(_OnTheCell):
    """:class:`~engine.capabilities.Reseedable` of a served cell that draws its tolerances per
    run: the server draws them from ``seed`` (the same draw as the cell in its own process).

    Refused with :class:`~engine.errors.CellBusy` while a motion another client started is
    running (the housing is placed anew: :mod:`engine.remote.server`).
    """

    def reseed(self, seed: int) -> None:
        """A seed :func:`~engine.capabilities.check_seed` refuses is refused here (BadInput),
        not converted: the server would refuse it the same."""
        self._root("reseed", check_seed(seed))


class RemoteMeasuringStation(_OnTheCell):
    """:class:`~engine.capabilities.MeasuringStation` of a served cell that measures its
    assembly (the server's station reads it; ``datum`` travels as plain lists and numbers,
    unconverted, so that the served cell checks it and refuses it as it does in its own
    process)."""

    def measure_seated(self, feature: str, datum: ArrayLike | None) -> SeatReading:
        pose = None if datum is None else np.asarray(datum).tolist()
        reading = self._root("measure_seated", feature, pose)
        assert isinstance(reading, SeatReading)
        return reading


#: The client's mixin of each capability the wire carries (by the Protocol's name).
MIXINS: dict[str, type[_OnTheCell]] = {"FaultInjector": RemoteFaultInjector,
                                       "Renderer": RemoteRenderer,
                                       "Persistable": RemotePersistable,
                                       "HexapodPlanner": RemoteHexapodPlanner,
                                       "Reseedable": RemoteReseedable,
                                       "MeasuringStation": RemoteMeasuringStation}


class RemoteCell(_OnTheCell):
    """Client of a :class:`~engine.remote.CellServer` (implements :class:`~engine.ports.Cell`).

    ``RemoteCell(...)`` connects and reads the server's hello; the object it returns is of a
    subclass with the mixins of the served cell's capabilities.

    Parameters
    ----------
    address : str
        The server's Unix socket.
    authkey : bytes
        The handshake key.
    connect_timeout : float
        [s] to wait for a connection.
    answer_timeout : float
        [s] a request may wait for its answer (beyond the cell time it sleeps); a server that
        does not answer in time is reported as stalled (see :mod:`engine.remote.link`).
    """

    _hello: dict[str, Any]

    def __new__(cls, address: str, authkey: bytes, *, connect_timeout: float = 5.0,
                answer_timeout: float = ANSWER_TIMEOUT) -> RemoteCell:
        link = Link(address, authkey, connect_timeout=connect_timeout,
                    answer_timeout=answer_timeout)
        try:
            hello = link.request("hello")
            if not isinstance(hello, dict) or hello.get("version") != WIRE_VERSION:
                raise ServerGone(f"the cell server at {address} speaks another version of the "
                                 "wire; restart it (`cell server stop`, then `cell server start`)")
        except BaseException:
            link.close()
            raise
        known = tuple(c for c in hello["capabilities"] if c in MIXINS)
        self = super().__new__(_with_capabilities(cls, known))
        self._link = link
        self._hello = hello
        return self

    def __init__(self, address: str, authkey: bytes, *, connect_timeout: float = 5.0,
                 answer_timeout: float = ANSWER_TIMEOUT) -> None:
        hello = self._hello
        link = self._link
        self.address = address
        self.mode = str(hello["mode"])
        self.rate = float(hello["rate"])
        link.rate = self.rate
        #: Names of the served cell's capabilities (``FaultInjector``, ``Renderer``, ...).
        self.capabilities: tuple[str, ...] = tuple(hello["capabilities"])
        #: Every device path and its methods, as the server offers them.
        self.offers: dict[str, list[str]] = dict(hello["offers"])
        attrs: dict[str, dict[str, Any]] = hello["attributes"]
        self._name = str(attrs[ROOT]["name"])
        self._clock = RemoteClock(link, self.mode == "realtime")
        self._arm = RemoteArm(link, "arm", tuple(attrs["arm"]["joint_names"]))
        self._tool_changer = RemoteToolChanger(link, "tool_changer")
        self._gripper = RemoteGripper(link, "gripper")
        self._screwdriver = RemoteScrewdriver(link, "screwdriver")
        self._rail = RemoteRail(link, "rail")
        self._table = RemoteTable(link, "table")
        self._wrist = RemoteWrist(link, "wrist")
        self._frames = RemoteFrames(link, "frames")
        self._subscriptions: list[Subscription] = []
        self._hexapods = {path.removeprefix("hexapods/"): RemoteHexapod(
            link, path, str(attrs[path]["name"])) for path in self.offers
            if path.startswith("hexapods/")}

    # -- the port ---------------------------------------------------------------------------
    @property
    def name(self) -> str:
        return self._name

    @property
    def clock(self) -> RemoteClock:
        return self._clock

    @property
    def arm(self) -> RemoteArm:
        return self._arm

    @property
    def tool_changer(self) -> RemoteToolChanger:
        return self._tool_changer

    @property
    def gripper(self) -> RemoteGripper:
        return self._gripper

    @property
    def screwdriver(self) -> RemoteScrewdriver:
        return self._screwdriver

    @property
    def rail(self) -> RemoteRail:
        return self._rail

    @property
    def table(self) -> RemoteTable:
        return self._table

    @property
    def wrist(self) -> RemoteWrist:
        return self._wrist

    @property
    def frames(self) -> RemoteFrames:
        return self._frames

    @property
    def hexapods(self) -> Mapping[str, RemoteHexapod]:
        return self._hexapods

    def components(self) -> list[Component]:
        return list(self._root("components"))

    def drain_events(self) -> list[DeviceEvent]:
        """Device events since this client's last call (every client sees every event)."""
        return list(self._root("drain_events"))

    def safe_stop(self) -> None:
        """Safe-stop the served cell; never raises (a broken link is reported by the caller's
        next request)."""
        with contextlib.suppress(DeviceError):
            self._root("safe_stop")

    def status(self) -> dict[str, Any]:
        return dict(self._root("status"))

    # -- the client's own -------------------------------------------------------------------
    def read(self) -> CellReading:
        """Every device state in one request (:class:`~engine.capabilities.CellReader`)."""
        reading: CellReading = self._root("read")
        return reading

    def subscribe(self, on_update: Callable[[Update], None], topics: Iterable[str] = TOPICS,
                  on_lost: Callable[[str], None] | None = None) -> Subscription:
        """Push: ``on_update(update)`` for every change the server publishes on ``topics``,
        from a thread and a connection of the subscription's own (:mod:`engine.remote.push`);
        ``close()`` the subscription to end it (closing the client ends it too)."""
        sub = Subscription(self._link, on_update, topics, on_lost)
        self._subscriptions = [s for s in self._subscriptions if s.active] + [sub]
        return sub

    def server_stats(self) -> dict[str, Any]:
        """Mode, rate, uptime, real-time factor, clients and stalls of the server."""
        return dict(self._link.request("stats"))

    def unanswered_for(self) -> float:
        """Seconds the oldest request of this client now waiting is overdue (0: none waits;
        :class:`~engine.capabilities.LinkedCell`). Sends nothing."""
        return self._link.unanswered_for()

    def link_stats(self) -> dict[str, int]:
        """Requests, connections, time-outs and dropped late replies of this client."""
        s = self._link.stats
        return {"requests": s.requests, "connections": s.connections, "timeouts": s.timeouts,
                "late_replies": s.late_replies}

    def close(self) -> None:
        """Close this client's connections and subscriptions (the server and the cell keep
        running)."""
        subs, self._subscriptions = self._subscriptions, []
        for sub in subs:
            sub.close()
        self._link.close()

    def __enter__(self) -> RemoteCell:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"RemoteCell({self.address!r})"


_CLASSES: dict[tuple[type[RemoteCell], tuple[str, ...]], type[RemoteCell]] = {}


def _with_capabilities(base: type[RemoteCell], capabilities: tuple[str, ...]
                       ) -> type[RemoteCell]:
    """``base`` with the mixins of ``capabilities`` (one class per set, made once)."""
    if not capabilities:
        return base
    kind = _CLASSES.get((base, capabilities))
    if kind is None:
        mixins = tuple(MIXINS[c] for c in capabilities)
        kind = type(f"{base.__name__}[{', '.join(capabilities)}]", (base, *mixins),
                    {"__module__": base.__module__, "__doc__": base.__doc__})
        _CLASSES[(base, capabilities)] = kind
    return kind


if TYPE_CHECKING:   # mypy proves the client implements the ports and the capabilities
    def _conforms(remote: RemoteCell, faults: RemoteFaultInjector, renderer: RemoteRenderer,
                  persistable: RemotePersistable, planner: RemoteHexapodPlanner,
                  reseedable: RemoteReseedable, station: RemoteMeasuringStation
                  ) -> tuple[Cell, CellReader, Closeable, LinkedCell, FaultInjector, Renderer,
                             Persistable, HexapodPlanner, Reseedable, MeasuringStation]:
        return (remote, remote, remote, remote, faults, renderer, persistable, planner,
                reseedable, station)
