"""What a cell server offers: a method table derived from the Protocols it carries.

The table is an allow-list computed once when the server starts, from the port Protocols of
:mod:`engine.ports` and the capability Protocols of :mod:`engine.capabilities` that the served
cell implements (``isinstance``). A request naming anything else — a private name, an attribute
of an implementation (``arm.core``), a method of a returned value — is refused with
:class:`~engine.remote.errors.NotOffered`, which lists what is offered.

Device paths
------------
``""`` (the cell)
    The methods of :class:`~engine.ports.Cell`, ``read`` (:class:`~engine.capabilities.
    CellReader`, always: the server reads the cell in one request) and the methods of every
    capability in :data:`CARRIED` the cell implements.
``"arm"``, ``"rail"``, ...
    Each property of ``Cell`` whose type is a port Protocol; the methods of that Protocol.
``"hexapods/<name>"``
    Each entry of a property typed ``Mapping[str, <port>]``.

The cell's clock (``Cell.clock``) is served by the ``now`` and ``sleep`` requests of the server
(sleeping waits for cell time, outside the cell lock). Data members of the Protocols
(``Cell.name``, ``Arm.joint_names``, ``Hexapod.name``) are constants of a device: a client gets
them once, in the server's hello (:meth:`MethodTable.attributes`).
"""

from __future__ import annotations

import functools
import inspect
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol, get_args, get_origin, get_type_hints

from ..capabilities import (
    CellReader,
    FaultInjector,
    HexapodPlanner,
    MeasuringStation,
    Persistable,
    Renderer,
    Reseedable,
)
from ..ports import Cell, Clock, Motion
from ..reading import CellReading, read_devices
from .errors import NotOffered

#: Path of the cell itself.
ROOT = ""
#: Optional capabilities the wire carries, offered when the served cell implements them (by
#: their Protocol's name; the client has one typed mixin for each). ``Closeable`` is not
#: carried — closing the served cell is the server's business — and ``CellReader`` is offered
#: by every server. ``Reseedable.reseed`` goes through the server's own method (refused while
#: another client's motion runs: :mod:`engine.remote.server`).
CARRIED: tuple[type, ...] = (FaultInjector, Renderer, Persistable, HexapodPlanner, Reseedable,
                             MeasuringStation)
#: Capabilities the wire does not carry, by name, with the reason.
NOT_CARRIED: Mapping[str, str] = {
    "Closeable": "closing the served cell is the server's business; a client closes its own "
                 "connections",
    "CellReader": "every client reads every device in one request (the client's own)",
    "MotionRecorder": "the `cell sim ...` commands own the cell in their own process; they are "
                      "refused while a server runs",
    "ReadyPose": "as MotionRecorder",
    "ReachChecker": "as MotionRecorder",
    "FreeRunningClock": "a clock's capability, not a cell's: the client's clock has its own "
                        "`realtime`",
    "LinkedCell": "the client's own: how long its requests wait for the server",
}

@dataclass(frozen=True)
class Members:
    """The public members of a Protocol.

    Attributes
    ----------
    methods : dict of str to inspect.Signature
        Methods, with their signatures (``self`` first).
    attributes : tuple of str
        Data members (annotations and properties).
    """

    methods: dict[str, inspect.Signature]
    attributes: tuple[str, ...]


def members_of(protocol: type) -> Members:
    """The public methods and data members of ``protocol`` (and of the Protocols it extends)."""
    methods: dict[str, inspect.Signature] = {}
    attributes: list[str] = []
    for klass in reversed(protocol.__mro__):
        if klass is object or klass.__module__ == "typing":   # Protocol, Generic
            continue
        for name, value in vars(klass).items():
            if name.startswith("_"):
                continue
            if inspect.isfunction(value):
                methods[name] = inspect.signature(value)
            elif isinstance(value, property) and name not in attributes:
                attributes.append(name)
        for name in vars(klass).get("__annotations__", {}):
            if not name.startswith("_") and name not in vars(klass) and name not in attributes:
                attributes.append(name)
    return Members(methods, tuple(attributes))


def _is_port(hint: Any) -> bool:
    return (isinstance(hint, type) and issubclass(hint, Protocol)
            and hint is not Clock)


@dataclass(frozen=True)
class CellLayout:
    """How the properties of :class:`~engine.ports.Cell` divide, by their types.

    Attributes
    ----------
    devices : dict of str to type
        Property name to port Protocol (``arm`` -> ``Arm``).
    families : dict of str to type
        Property typed ``Mapping[str, <port>]`` to that port (``hexapods`` -> ``Hexapod``).
    data : tuple of str
        The other properties except the clock (``name``): constants sent at hello.
    """

    devices: dict[str, type]
    families: dict[str, type]
    data: tuple[str, ...]


@functools.cache
def cell_layout() -> CellLayout:
    """The :class:`CellLayout` of :class:`~engine.ports.Cell` (computed once)."""
    devices: dict[str, type] = {}
    families: dict[str, type] = {}
    data: list[str] = []
    for name, value in vars(Cell).items():
        if not isinstance(value, property) or value.fget is None:
            continue
        hint = get_type_hints(value.fget)["return"]
        if _is_port(hint):
            devices[name] = hint
        elif get_origin(hint) is Mapping and _is_port(get_args(hint)[1]):
            families[name] = get_args(hint)[1]
        elif hint is not Clock:
            data.append(name)
    return CellLayout(devices, families, tuple(data))


def cell_devices(cell: Cell) -> dict[str, tuple[type, Any]]:
    """``path -> (port Protocol, device)`` for every device of ``cell`` (module docstring)."""
    layout = cell_layout()
    out: dict[str, tuple[type, Any]] = {n: (p, getattr(cell, n))
                                        for n, p in layout.devices.items()}
    for name, port in layout.families.items():
        family: Mapping[str, Any] = getattr(cell, name)
        for key in sorted(family):
            out[f"{name}/{key}"] = (port, family[key])
    return out


@dataclass(frozen=True, eq=False)
class Entry:
    """One offered method.

    Attributes
    ----------
    fn : callable
        What the server calls (the device's bound method, or the server's own implementation).
    signature : inspect.Signature
        The Protocol's signature (``self`` first); arguments are bound to it before the call.
    motion : bool
        The Protocol says it returns a :class:`~engine.ports.Motion` (sent as a reference).
    per_session : bool
        ``fn`` takes the client session first (event cursors).
    """

    fn: Callable[..., Any]
    signature: inspect.Signature
    motion: bool = False
    per_session: bool = False

    @functools.cached_property
    def positional(self) -> tuple[float, float]:
        """Fewest and most positional arguments a call without keywords may pass (the fast
        check; any other call is bound to the signature)."""
        params = list(self.signature.parameters.values())[1:]
        if any(p.kind is p.KEYWORD_ONLY and p.default is p.empty for p in params):
            return (float("inf"), 0.0)
        named = [p for p in params if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)]
        most = float("inf") if any(p.kind is p.VAR_POSITIONAL for p in params) else len(named)
        return (float(sum(p.default is p.empty for p in named)), float(most))


def _returns_motion(signature: inspect.Signature) -> bool:
    # the annotation is a string where the Protocol's module postpones annotations
    return signature.return_annotation in (Motion, "Motion")


class MethodTable:
    """The allow-list of one served cell (see the module docstring).

    Parameters
    ----------
    cell : Cell
        The served cell.
    own : mapping of (path, method) to callable, optional
        Methods the server implements itself instead of the device's (``drain_events`` and
        ``wrist.poll``, with a cursor per client); each takes the client session first.

    Raises
    ------
    TypeError
        When the cell lacks a member of a port (the server refuses to start).
    """

    def __init__(self, cell: Cell,
                 own: Mapping[tuple[str, str], Callable[..., Any]] | None = None) -> None:
        own = dict(own or {})
        self.capabilities = tuple(p.__name__ for p in CARRIED if isinstance(cell, p))
        self._entries: dict[str, dict[str, Entry]] = {}
        self._attributes: dict[str, dict[str, Any]] = {}
        served: list[tuple[str, type, Any]] = [(ROOT, Cell, cell),
                                               (ROOT, CellReader, _Reader(cell))]
        served += [(ROOT, p, cell) for p in CARRIED if isinstance(cell, p)]
        served += [(path, port, dev) for path, (port, dev) in cell_devices(cell).items()]
        for path, protocol, obj in served:
            members = members_of(protocol)
            entries = self._entries.setdefault(path, {})
            for name, sig in members.methods.items():
                mine = own.pop((path, name), None)
                entries[name] = Entry(mine if mine is not None else _member(obj, path, name),
                                      sig, motion=_returns_motion(sig),
                                      per_session=mine is not None)
            if protocol is not Cell and members.attributes:
                self._attributes.setdefault(path, {}).update(
                    {a: _member(obj, path, a) for a in members.attributes})
        self._attributes[ROOT] = {a: getattr(cell, a) for a in cell_layout().data}
        if own:
            raise TypeError(f"the cell server implements methods no Protocol has: {sorted(own)}")

    def lookup(self, path: str, method: str) -> Entry:
        """The entry of ``path``'s ``method``; :class:`NotOffered` (listing what is) otherwise."""
        try:
            return self._entries[path][method]
        except KeyError:
            raise self._refusal(path, method) from None
        except TypeError:     # an unhashable path or name from a client
            raise self._refusal(str(path), str(method)) from None

    def check_arguments(self, path: str, method: str, entry: Entry, args: tuple[Any, ...],
                        kwargs: dict[str, Any]) -> None:
        """Refuse arguments that do not fit the Protocol's signature (:class:`NotOffered`)."""
        fewest, most = entry.positional
        if not kwargs and fewest <= len(args) <= most:
            return
        try:
            entry.signature.bind(None, *args, **kwargs)
        except TypeError as exc:
            raise NotOffered(f"{_label(path)}.{method} takes {_plain(entry.signature)}; {exc}"
                             ) from None

    def offers(self) -> dict[str, list[str]]:
        """Every path and its methods (sorted), as the hello tells the client."""
        return {p: sorted(m) for p, m in self._entries.items()}

    def attributes(self) -> dict[str, dict[str, Any]]:
        """The data members of every path (constants of a device), for the hello."""
        return {p: dict(v) for p, v in self._attributes.items()}

    def _refusal(self, path: str, method: str) -> NotOffered:
        if path in self._entries:
            offered = ", ".join(self._entries[path])
            return NotOffered(f"the cell server does not offer {_label(path)}.{method}; "
                              f"{_label(path)} offers: {offered}")
        devices = ", ".join(_label(p) for p in self._entries)
        return NotOffered(f"the cell server does not offer {_label(path)}.{method}: it has no "
                          f"device {path!r}; its devices are: {devices}")


def _member(obj: Any, path: str, name: str) -> Any:
    """The member ``name`` a Protocol names (read once, when the table is built)."""
    try:
        return getattr(obj, name)
    except AttributeError:
        raise TypeError(f"the served cell's {_label(path)} ({type(obj).__name__}) has no "
                        f"{name}, which its port requires") from None


class _Reader:
    """:class:`~engine.capabilities.CellReader` of any cell: its own ``read`` when it has one,
    else every device once (decided once, not at every read)."""

    def __init__(self, cell: Cell) -> None:
        self.read: Callable[[], CellReading] = (
            cell.read if isinstance(cell, CellReader) else functools.partial(read_devices, cell))


def _plain(signature: inspect.Signature) -> str:
    """``(kind, device='', *, count=1)``: the signature without ``self`` and annotations."""
    empty = inspect.Parameter.empty
    params = [p.replace(annotation=empty) for p in list(signature.parameters.values())[1:]]
    return str(signature.replace(parameters=params, return_annotation=empty))


def _label(path: str) -> str:
    return "cell" if path == ROOT else path
