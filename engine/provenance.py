"""Who taught an entry, where, when, how and in which cell configuration.

Every skill carries a :class:`Provenance` (thesis 2.3.2 stores named skills; the mongodb_store
habit of automatic ``inserted_by`` / ``inserted_at`` metadata is kept and extended with the cell
state, so a replay under a different configuration can be flagged later).
"""

from __future__ import annotations

import datetime as dt
import getpass
import os
import socket
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Literal, cast, get_args

from engine.errors import SchemaError, excerpt

Source = Literal["teach", "import", "learned"]
#: Valid values of :attr:`Provenance.source`.
SOURCES: tuple[str, ...] = get_args(Source)
#: Keys of :attr:`Provenance.cell_state` the cell knows about (others are kept as given).
CELL_STATE_KEYS = ("tool", "rail_position", "table_index", "hexapods")


def current_user() -> str:
    """Login name of the operator (``getpass.getuser``; "unknown" when it cannot be found)."""
    try:
        return getpass.getuser()
    except (OSError, KeyError):
        return os.environ.get("USER", "unknown")


def current_host() -> str:
    """Host name of this computer."""
    return socket.gethostname() or "unknown"


def pid_alive(pid: int) -> bool:
    """Whether a process ``pid`` exists on this host (a zombie counts as gone)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii") as f:
            return f.read().rsplit(")", 1)[-1].split()[0] != "Z"
    except (OSError, IndexError):
        return True


def utc_now() -> str:
    """Current UTC time as ISO 8601 with microseconds and a ``Z`` suffix."""
    return iso_from_datetime(dt.datetime.now(dt.UTC))


def iso_from_datetime(t: dt.datetime) -> str:
    """UTC ISO 8601 text (``2026-12-14T17:00:00.000000Z``) of an aware datetime."""
    return t.astimezone(dt.UTC).strftime("%Y-%m-%dT%H:%M:%S.%fZ")


def write_stamp(clock: Callable[[], str] = utc_now) -> tuple[str, str]:
    """``(user@host, time)`` recorded on every write."""
    return f"{current_user()}@{current_host()}", clock()


@dataclass(frozen=True)
class Provenance:
    """Origin of a stored entry.

    Attributes
    ----------
    author : str
        OS user who created the content.
    host : str
        Computer it was created on.
    time : str
        UTC ISO 8601 time of creation.
    source : {"teach", "import", "learned"}
        Taught by demonstration, imported from a file, or learned (e.g. generalised from a
        skill family).
    robot : str
        Robot model the skill was taught on ("" when unknown).
    cell_state : dict
        Cell configuration when taught, where known: ``tool`` (mounted tool), ``rail_position``
        (m), ``table_index`` (int), ``hexapods`` (configuration per hexapod); JSON values.
    origin : dict or None
        Provenance of the entry this one was imported or derived from.
    """

    author: str
    host: str
    time: str
    source: Source = "teach"
    robot: str = ""
    cell_state: dict[str, Any] = field(default_factory=dict)
    origin: dict[str, Any] | None = None

    @classmethod
    def now(cls, source: Source = "teach", *, robot: str = "",
            cell_state: Mapping[str, Any] | None = None, origin: Mapping[str, Any] | None = None,
            clock: Callable[[], str] = utc_now) -> Provenance:
        """Provenance for content created now by the current OS user on this host."""
        check_source(source)
        return cls(author=current_user(), host=current_host(), time=clock(), source=source,
                   robot=robot, cell_state=dict(cell_state or {}),
                   origin=None if origin is None else dict(origin))

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON form."""
        d: dict[str, Any] = {"author": self.author, "host": self.host, "time": self.time,
                             "source": self.source, "robot": self.robot,
                             "cell_state": dict(self.cell_state)}
        if self.origin is not None:
            d["origin"] = dict(self.origin)
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Provenance:
        """Inverse of :meth:`to_dict`; :class:`SchemaError` when keys or types are wrong."""
        if not isinstance(d, Mapping):
            raise SchemaError(f"provenance must be an object, got {type(d).__name__}")
        missing = [k for k in ("author", "host", "time", "source") if k not in d]
        if missing:
            raise SchemaError(f"provenance lacks {missing}; expected author, host, time, source")
        for k in ("author", "host", "time", "robot"):
            if k in d and not isinstance(d[k], str):
                raise SchemaError(f"provenance {k} must be text, got {excerpt(d[k])}")
        if not is_iso_time(d["time"]):
            raise SchemaError(f"provenance time must be a UTC ISO 8601 time such as "
                              f"2026-01-31T12:00:00Z, got {excerpt(d['time'])}")
        check_source(d["source"])
        cell_state = d.get("cell_state", {})
        if not isinstance(cell_state, dict):
            raise SchemaError(f"provenance cell_state must be an object, got {excerpt(cell_state)}")
        origin = d.get("origin")
        if origin is not None and not isinstance(origin, dict):
            raise SchemaError(f"provenance origin must be an object, got {excerpt(origin)}")
        return cls(author=d["author"], host=d["host"], time=d["time"],
                   source=cast(Source, d["source"]), robot=d.get("robot", ""),
                   cell_state=dict(cell_state), origin=None if origin is None else dict(origin))


def is_iso_time(value: object) -> bool:
    """``value`` is an ISO 8601 date and time, as :func:`utc_now` writes (a ``Z`` suffix or an
    offset)."""
    if not isinstance(value, str) or len(value) > 40:
        return False
    try:
        dt.datetime.fromisoformat(value.replace("Z", "+00:00"))
    except ValueError:
        return False
    return True


def check_source(source: object) -> None:
    """Raise :class:`SchemaError` unless ``source`` is one of :data:`SOURCES`."""
    if source not in SOURCES:
        raise SchemaError(f"provenance source must be one of {list(SOURCES)}, got "
                          f"{excerpt(source)}")
