"""Events that devices and the runtime publish (frozen dataclasses, JSON-friendly).

Devices append :class:`DeviceEvent` records as they act (brake released, latch closed,
protective stop, fault); the executor drains them into the run journal. Wrist inputs arrive as
:class:`WristEvent`; :class:`WristEventQueue` is the one model of the wrist that the fake and the
simulated cell share, so both twins queue the same events for the same presses.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any, Literal

from .errors import BadInput

#: The four inputs on the robot's wrist (thesis 2.3.1, Fig. 2.12).
WristInput = Literal["switch1", "switch2", "button_a", "button_b"]
WRIST_INPUTS: tuple[WristInput, ...] = ("switch1", "switch2", "button_a", "button_b")
#: The two inputs that hold a position (toggle switches); the other two are momentary buttons.
WRIST_SWITCHES: tuple[WristInput, ...] = ("switch1", "switch2")

#: Severity of a device event.
Level = Literal["info", "warning", "error"]


@dataclass(frozen=True)
class DeviceEvent:
    """Something a device did or refused.

    Parameters
    ----------
    time : float
        Cell clock time [s].
    device : str
        Device name (``arm``, ``tool_changer``, ``rail``, ``table``, ``H1``, ...).
    kind : str
        Short machine-readable tag (``brakes_released``, ``latched``, ``protective_stop``,
        ``interlock``, ``fault``, ...).
    message : str
        One line for the operator.
    level : {"info", "warning", "error"}
    data : dict
        JSON-serialisable details (margins, values, limits).
    """

    time: float
    device: str
    kind: str
    message: str
    level: Level = "info"
    data: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form for journals and ``--json`` output."""
        return asdict(self)


@dataclass(frozen=True)
class WristEvent:
    """A press or toggle of one of the wrist inputs.

    Parameters
    ----------
    time : float
        Cell clock time [s].
    input : {"switch1", "switch2", "button_a", "button_b"}
    value : bool
        New switch position, or True for a button press.
    source : str
        ``wrist`` for the real inputs, ``keyboard`` for the console's keys, ``script``.
    user : str
        Who pressed it (OS user for the console; empty for the hardware).
    """

    time: float
    input: WristInput
    value: bool
    source: str = "wrist"
    user: str = ""

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form for journals."""
        return asdict(self)


class WristEventQueue:
    """The wrist's two toggle switches and two momentary buttons, with their LEDs.

    Implements :class:`engine.ports.WristInputs` (``poll``, ``leds``, ``set_led``) and lets
    scripts and tests stand in for the operator's hand (:meth:`press`, :meth:`toggle`). The
    semantics are those of the physical wrist (thesis 2.3.1, Fig. 2.12):

    * ``switch1`` and ``switch2`` hold a position. :meth:`press` without a value flips it, with
      a value sets it; either way one event carries the new position. Setting a switch to the
      position it already has still queues an event (a script asks for a state; the engine's
      handlers are idempotent and the position may differ from the device it drives).
    * ``button_a`` and ``button_b`` are momentary: every press queues one event with
      ``value=True``; a release (``value=False``) does not exist and is refused.
    * The LEDs are outputs only: :meth:`set_led` never changes a switch position nor queues an
      event. The engine lights them from the device state.

    Safe to press from one thread and poll from another.

    Parameters
    ----------
    now : callable
        The cell clock's ``now`` [s]; stamps every event.
    """

    def __init__(self, now: Callable[[], float]) -> None:
        self._now = now
        self._lock = threading.Lock()
        self._queue: list[WristEvent] = []
        self._leds: dict[WristInput, bool] = dict.fromkeys(WRIST_INPUTS, False)
        self._switches: dict[WristInput, bool] = dict.fromkeys(WRIST_SWITCHES, False)

    # -- the port ---------------------------------------------------------------------------
    def poll(self) -> list[WristEvent]:
        """Events since the last poll, oldest first."""
        with self._lock:
            out, self._queue = self._queue, []
        return out

    def leds(self) -> dict[WristInput, bool]:
        """LED state per input."""
        with self._lock:
            return dict(self._leds)

    def set_led(self, which: WristInput, on: bool) -> None:
        """Switch one LED (BadInput for an unknown input)."""
        check_wrist_input(which)
        with self._lock:
            self._leds[which] = bool(on)

    # -- the operator's hand ----------------------------------------------------------------
    def switches(self) -> dict[WristInput, bool]:
        """Position of each switch (True: on)."""
        with self._lock:
            return dict(self._switches)

    def press(self, which: WristInput, value: bool | None = None, *, source: str = "script",
              user: str = "") -> WristEvent:
        """Press a button, or flip a switch (``value=None``) or set it to ``value``.

        Parameters
        ----------
        which : {"switch1", "switch2", "button_a", "button_b"}
        value : bool or None
            Switches: the position to set, None to flip. Buttons: None or True (a press);
            False is refused with BadInput (buttons are momentary).
        source : str
            ``wrist``, ``keyboard`` or ``script`` (see :class:`WristEvent`).
        user : str
            Who pressed it.

        Returns
        -------
        WristEvent
            The queued event.
        """
        check_wrist_input(which)
        if which in WRIST_SWITCHES:
            return self._set_switch(which, value, source, user)
        if value is not None and not value:
            raise BadInput(f"Expected value True or None for momentary button {which!r}, got "
                           f"{value!r}; buttons have no off position (only switch1/switch2 do)")
        with self._lock:
            return self._queue_event(which, True, source, user)

    def toggle(self, which: WristInput, value: bool, *, source: str = "script",
               user: str = "") -> WristEvent:
        """Set switch ``which`` to ``value`` and queue the event (BadInput for a button)."""
        check_wrist_input(which)
        if which not in WRIST_SWITCHES:
            raise BadInput(f"Expected a switch {list(WRIST_SWITCHES)}, got button {which!r}; "
                           f"press buttons with press()")
        return self._set_switch(which, bool(value), source, user)

    def _set_switch(self, which: WristInput, value: bool | None, source: str,
                    user: str) -> WristEvent:
        with self._lock:  # read, flip and queue in one step: two hands never lose a flip
            position = not self._switches[which] if value is None else bool(value)
            self._switches[which] = position
            return self._queue_event(which, position, source, user)

    def _queue_event(self, which: WristInput, value: bool, source: str, user: str) -> WristEvent:
        """Stamp and queue one event; the caller holds the lock."""
        event = WristEvent(self._now(), which, value, source, user)
        self._queue.append(event)
        return event


def check_wrist_input(which: object) -> WristInput:
    """``which`` if it names a wrist input, else BadInput listing the four."""
    if which not in WRIST_INPUTS:
        raise BadInput(f"Expected a wrist input in {list(WRIST_INPUTS)}, got {which!r}")
    return which
