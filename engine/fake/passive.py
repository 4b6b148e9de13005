"""Passive hardware of the fake cell: hexapods, the linear rail and the rotary table.

Brakes (plungers) release and engage as :mod:`engine.interlocks` allows (rules 1 and 8); a
``brake_fails`` fault leaves the brakes released and raises a DeviceFault.
"""

from __future__ import annotations

import numpy as np

from ..interlocks import (
    RAIL,
    TABLE,
    PassivePart,
    check_engage_plungers,
    check_release,
    hexapod_part,
    rail_part,
    table_part,
)
from ..ports import HexapodState, RailState, TableState
from .world import FakeWorld


def _check_release(w: FakeWorld, part: PassivePart) -> None:
    w.sync()
    with w.refusals():
        check_release(part, w.changer_state(), w.arm_state())


def _engage(w: FakeWorld, device: str, what: str) -> None:
    if w.take_fault("brake_fails", device):
        w.stuck.add(device)
        raise w.fault(device, f"{device}: {what} did not engage; the part is free: keep it "
                              f"latched (the arm holds it) and retry engaging")
    w.stuck.discard(device)


class FakeHexapod:
    """A passive hexapod whose top plate the arm carries while its brakes are released."""

    def __init__(self, world: FakeWorld, name: str) -> None:
        self._w = world
        self.name = name

    def state(self) -> HexapodState:
        """Brakes, top-plate pose, leg lengths and the smallest leg-limit margin."""
        self._w.sync()
        h = self._w.hexapods[self.name]
        return HexapodState(self.name, h.brakes, h.top.copy(), h.leg_lengths(h.top),
                            h.margin(h.top))

    def release_brakes(self) -> None:
        """Release the leg brakes; only while latched onto this hexapod's top plate."""
        w = self._w
        h = w.hexapods[self.name]
        _check_release(w, hexapod_part(self.name, h.brakes))
        if h.brakes:
            h.brakes = False
            w.guided_at[self.name] = h.top.copy()
            w.emit(self.name, "brakes_released", f"{self.name} leg brakes released")

    def engage_brakes(self) -> None:
        """Engage the leg brakes (DeviceFault if a brake does not engage)."""
        w = self._w
        w.sync()
        h = w.hexapods[self.name]
        if h.brakes:
            return
        _engage(w, self.name, "the leg brakes")
        h.brakes = True
        w.emit(self.name, "brakes_engaged", f"{self.name} leg brakes engaged",
               margin=h.margin(h.top))


class FakeRail:
    """The passive rail: the arm pushes the carriage while latched to the anchor."""

    def __init__(self, world: FakeWorld) -> None:
        self._w = world

    def state(self) -> RailState:
        """Position and brakes."""
        self._w.sync()
        return RailState(self._w.rail_position, self._w.rail_brakes)

    def release_brakes(self) -> None:
        """Release; only while latched onto the rail anchor."""
        w = self._w
        _check_release(w, rail_part(w.rail_brakes))
        if w.rail_brakes:
            w.rail_brakes = False
            w.guided_at[RAIL] = np.array([w.rail_position])
            w.emit(RAIL, "brakes_released", "Rail brakes released",
                   position=w.rail_position)

    def engage_brakes(self) -> None:
        """Engage the carriage brakes."""
        w = self._w
        w.sync()
        if w.rail_brakes:
            return
        _engage(w, RAIL, "the carriage brakes")
        w.rail_brakes = True
        w.emit(RAIL, "brakes_engaged", f"Rail brakes engaged at {w.rail_position:.4f} m",
               position=w.rail_position)


class FakeTable:
    """The passive rotary table, turned through its handle while the plungers are retracted."""

    def __init__(self, world: FakeWorld) -> None:
        self._w = world

    def state(self) -> TableState:
        """Angle, index and plungers."""
        self._w.sync()
        return TableState(self._w.table_angle, self._w.table_index(), self._w.plungers)

    def retract_plungers(self) -> None:
        """Retract; only while latched onto the table handle."""
        w = self._w
        _check_release(w, table_part(w.plungers))
        if w.plungers:
            w.plungers = False
            k = w.table_index()
            w.guided_at[TABLE] = np.array([w.table_angle, -1.0 if k is None else float(k)])
            w.emit(TABLE, "plungers_retracted", "Table plungers retracted")

    def engage_plungers(self) -> None:
        """Engage; only at an index angle."""
        w = self._w
        w.sync()
        if w.plungers:
            return
        with w.refusals():
            check_engage_plungers(self.state(), w.config.index_angles)
        _engage(w, TABLE, "the index plungers")
        w.plungers = True
        w.emit(TABLE, "plungers_engaged", f"Table plungers engaged at index {w.table_index()}")


