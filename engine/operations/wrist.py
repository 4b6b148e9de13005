"""The wrist vocabulary (thesis 2.3.1, Fig. 2.12) and the press journal.

* Switch 1 toggles gravity compensation, switch 2 locks/unlocks the tool changer, button A
  (blue) marks the current configuration, button B (green) toggles the tool changer's air.
  The real inputs (``cell.wrist``) and the console's keys ``1``, ``2``, ``a``, ``b`` go
  through the same :func:`apply_wrist`; refusals (interlocks, faults) are reported in the
  :class:`WristOutcome`, never raised, and the LEDs always show the real device state.
* Every press is journalled with its source and user in the store, one table per UTC day
  (:func:`journal_presses`, :func:`read_presses`).

:func:`apply_wrist` and :func:`press` run wherever the cell is driven (the console's cell
driver thread); the journal functions touch only the store.
"""

from __future__ import annotations

import datetime as dt
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from ..errors import DeviceError
from ..events import WristEvent, WristInput
from ..ports import Cell
from ..provenance import write_stamp
from ..store import SkillStore

#: Operator names of the wrist inputs.
WRIST_NAMES: dict[WristInput, str] = {"switch1": "switch 1", "switch2": "switch 2",
                                      "button_a": "button A", "button_b": "button B"}
#: Table (file stem) of one day's presses, ``PRESS_JOURNAL.format(day="20260102")``.
PRESS_JOURNAL = "console/presses-{day}"


@dataclass(frozen=True)
class WristOutcome:
    """What a wrist input did.

    Attributes
    ----------
    event : WristEvent
        The input, with its source and user.
    ok : bool
        False when the cell refused (interlock, fault).
    message : str
        One line for the operator ("gravity compensation on", "refused: ...").
    mark : bool
        Button A: the caller takes a mark of the current configuration.
    """

    event: WristEvent
    ok: bool
    message: str
    mark: bool = False


def wrist_value(cell: Cell, which: WristInput) -> bool:
    """The state a press of ``which`` moves to (the opposite of the current one; buttons
    always press)."""
    if which == "switch1":
        return not cell.arm.state().gravity_compensation
    if which == "switch2":
        return not cell.tool_changer.state().locked
    if which == "button_b":
        return not cell.tool_changer.state().air
    return True


def marked(time: float, *, source: str, user: str) -> WristOutcome:
    """Button A: a mark needs no device action (the caller marks its latest snapshot)."""
    return WristOutcome(WristEvent(time=time, input="button_a", value=True, source=source,
                                   user=user), True, "configuration marked", mark=True)


def press(cell: Cell, which: WristInput, *, source: str, user: str) -> WristOutcome:
    """A press standing for a wrist input (a console key): toggles what ``which`` drives,
    stamped with the cell clock."""
    event = WristEvent(time=cell.clock.now(), input=which, value=wrist_value(cell, which),
                       source=source, user=user)
    return apply_wrist(cell, event)


def apply_wrist(cell: Cell, event: WristEvent) -> WristOutcome:
    """Carry out one wrist input on the cell.

    ``event.value`` is the switch position asked for (True: on / locked); buttons toggle.
    Refusals are reported, never raised; the switch LEDs always show the real device state.
    """
    which = event.input
    try:
        if which == "switch1":
            cell.arm.set_gravity_compensation(event.value)
            msg = "gravity compensation " + ("on" if event.value else "off")
        elif which == "switch2":
            if event.value:
                cell.tool_changer.lock()
                attached = cell.tool_changer.state().attached
                msg = "tool changer locked" + (f" onto {attached}" if attached else "")
            else:
                cell.tool_changer.unlock()
                msg = "tool changer unlocked"
        elif which == "button_b":
            air = not cell.tool_changer.state().air
            cell.tool_changer.set_air(air)
            msg = "air " + ("on" if air else "off")
        else:
            return WristOutcome(event, True, "configuration marked", mark=True)
        ok = True
    except DeviceError as exc:
        ok, msg = False, f"refused: {exc}"
    sync_leds(cell)
    return WristOutcome(event, ok, msg)


def leds_from_devices(gravity_compensation: bool, locked: bool, air: bool
                      ) -> dict[WristInput, bool]:
    """What the LEDs of switch 1, switch 2 and button B show: the state of the device each
    drives (gravity compensation, the tool changer's latch, its air), whoever changed it."""
    return {"switch1": bool(gravity_compensation), "switch2": bool(locked),
            "button_b": bool(air)}


def sync_leds(cell: Cell) -> None:
    """Light the LEDs of switch 1, switch 2 and button B from the devices they drive
    (:func:`leds_from_devices`; a cell that refuses the LEDs is left as it is)."""
    try:
        tc = cell.tool_changer.state()
        leds = leds_from_devices(cell.arm.state().gravity_compensation, tc.locked, tc.air)
        for which, on in leds.items():
            cell.wrist.set_led(which, on)
    except DeviceError:
        pass


def _utc_day() -> str:
    return dt.datetime.now(dt.UTC).strftime("%Y%m%d")


def journal_presses(store: SkillStore, batch: Sequence[WristOutcome], *,
                    day: Callable[[], str] = _utc_day) -> int:
    """Append presses to the store's press journal of today (UTC), in one write.

    Each row is the event (``time``, ``input``, ``value``, ``source``, ``user``) with ``ok``,
    ``message``, ``at`` (UTC time of the write) and ``console`` (``user@host`` that wrote it).
    Returns the number of rows written.
    """
    if not batch:
        return 0
    console_id, at = write_stamp()
    rows = [{**o.event.to_dict(), "ok": o.ok, "message": o.message, "at": at,
             "console": console_id} for o in batch]
    with store.db.transaction() as tx:
        tx.table(PRESS_JOURNAL.format(day=day()), "presses", keyed=False).insert_multiple(rows)
    return len(rows)


def read_presses(store: SkillStore, day: str | None = None) -> list[dict[str, Any]]:
    """The journalled presses of one UTC ``day`` (``YYYYMMDD``; default today), oldest first."""
    name = PRESS_JOURNAL.format(day=day or _utc_day())
    with store.db.snapshot() as tx:
        if not tx.file_exists(name):
            return []
        return [dict(row) for row in tx.table(name, "presses", keyed=False)]
