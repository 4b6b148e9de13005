"""Errors raised by the cell runtime (:mod:`engine`).

Every error is an :class:`EngineError`. Each class carries a ``kind`` that the command line maps
to an exit code (``console.cli.EXIT_CODES``): ``not_found`` 3, ``conflict`` 4, ``busy`` 5,
``bad_input`` 2 and ``error`` 1. Messages are meant for the operator: they say what was expected,
what was found and what to do next, in one line. A message quotes an operator's input through
:func:`excerpt`, so a long input (a pasted file, a runaway name) is never echoed whole.
"""

from __future__ import annotations

#: Characters of an input quoted in a message (see :func:`excerpt`).
EXCERPT_LIMIT = 40


def excerpt(value: object, limit: int = EXCERPT_LIMIT, *, quote: bool = True) -> str:
    """A short quotation of an input for an error message or a notification.

    Parameters
    ----------
    value : object
        What the operator gave (a name, a field, a value read from a file).
    limit : int
        Characters quoted at most (of the text for a ``str``, of ``repr`` otherwise).
    quote : bool
        Quote a ``str`` as ``repr`` does (False: the text as it is, for ``KEY=VALUE`` echoes).

    Returns
    -------
    str
        ``repr(value)`` (or the text) when that is short; otherwise its first ``limit``
        characters, then ``…`` and the full length, e.g. ``'aaaa'… (300 characters)``.
    """
    text = value if isinstance(value, str) else repr(value)
    shown = repr if quote and isinstance(value, str) else str
    if len(text) <= limit:
        return shown(text)
    return f"{shown(text[:limit])}… ({len(text)} characters)"


class EngineError(Exception):
    """Base class of every error raised by :mod:`engine`."""

    #: Exit-code family of the error (see the module docstring).
    kind: str = "error"


class NotFound(EngineError):
    """A named entry (skill, frame, job, version, file) does not exist."""

    kind = "not_found"


class Conflict(EngineError):
    """A write lost a race or would overwrite an entry without saying so.

    Attributes
    ----------
    name : str
        Name of the entry.
    expected : int or None
        Version the writer said it replaces (None: the entry must not exist yet).
    current : int or None
        Version found in the store (None: no current entry).
    written_by : str
        ``user@host`` that wrote the current version ("" when unknown).
    written_at : str
        UTC ISO 8601 time of that write ("" when unknown).
    """

    kind = "conflict"

    def __init__(self, message: str, *, name: str = "", expected: int | None = None,
                 current: int | None = None, written_by: str = "",
                 written_at: str = "") -> None:
        super().__init__(message)
        self.name = name
        self.expected = expected
        self.current = current
        self.written_by = written_by
        self.written_at = written_at


class StoreCorrupt(EngineError):
    """A store file does not parse or does not have the expected layout.

    The store never replaces such a file; the message names it and the command that restores the
    last good copy (``cell skills store recover``).
    """

    kind = "error"


class StoreBusy(EngineError):
    """The store lock could not be taken within the timeout (another process holds it)."""

    kind = "busy"


class InvalidSkill(EngineError):
    """A skill (name, kind or payload) is not acceptable; nothing was written."""

    kind = "bad_input"


class SchemaError(InvalidSkill):
    """A document or payload does not match its schema (missing key, wrong shape or type)."""


class BadInput(EngineError):
    """Any other input from the operator that cannot be used (a malformed CSV, a bad option)."""

    kind = "bad_input"


class DeviceError(EngineError):
    """A device refused or failed an action. The cell is left in a safe state.

    Attributes
    ----------
    device : str
        Name of the device (``arm``, ``tool_changer``, ``rail``, ``table``, a hexapod name, ...).
    """

    kind = "error"

    def __init__(self, message: str, *, device: str = "") -> None:
        super().__init__(message)
        self.device = device


class InterlockError(DeviceError):
    """An action was refused by a safety interlock (nothing moved, nothing was released)."""


class ProtectiveStop(DeviceError):
    """A limit (torque, velocity, leg length or joint angle) was reached during motion and the
    device stopped. The motion must be reset with ``reset_protective_stop`` before moving on."""


class DeviceFault(DeviceError):
    """A device did not do what it was told (a lock that failed, a brake that did not engage,
    a gripper that slipped, a screw that did not reach torque, a collision)."""


class ControllerLost(DeviceFault):
    """The cell's controller stopped answering, or the connection to it broke (a stalled or
    stopped cell server). Nothing it reported since can be trusted: a run ends (``failed``,
    with this reason) instead of taking a state's ``failed`` outcome."""


class CellBusy(EngineError):
    """Another run or console controls the cell."""

    kind = "busy"
