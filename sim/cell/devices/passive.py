"""Passive hardware moved by the robot: rail, rotary table, hexapods (thesis 2.1.4).

Brakes and plungers release and engage as :mod:`engine.interlocks` allows (rules 1 and 8).
Releasing makes the cell step full dynamics (:mod:`sim.cell.core`).
Engaging while the arm still moves the part is a drag: the brakes engage and the motion ends in
a protective stop. ``brake_fails`` leaves the part free (the arm keeps holding it) and raises
:class:`~engine.errors.DeviceFault`.
"""

from __future__ import annotations

import numpy as np

from engine.errors import DeviceFault
from engine.interlocks import (
    RAIL,
    RAIL_ANCHOR,
    TABLE,
    TABLE_HANDLE,
    PassivePart,
    check_engage_plungers,
    check_release,
    hexapod_part,
    rail_part,
    table_part,
)
from engine.ports import HexapodState, RailState, TableState

from ..core import CellCore


def _check_release(c: CellCore, part: PassivePart) -> None:
    with c.refusals():
        check_release(part, c.changer_state(), c.arm_state())


def _engage(c: CellCore, device: str, what: str, coupling: str) -> None:
    """Fault check before engaging; raises DeviceFault for ``brake_fails``."""
    if c.faults.take("brake_fails", device):
        c.emit(device, "fault", f"{device}: the {what} did not engage (injected brake_fails)",
               "error", fault="brake_fails")
        raise DeviceFault(f"{device}: the {what} did not engage; the part is free: keep it "
                          f"latched (the arm holds it) and engage again", device=device)


def _after_engage(c: CellCore, device: str, coupling: str) -> None:
    """A motion still moving the just-braked part is a drag (protective stop)."""
    if c.dynamic:
        c.configure_motors()
    if c.moving and c.locked and c.attached == coupling:
        c.protective_stop(f"{device}: engaged while the arm was still moving it; the arm "
                          f"would drag a braked part", device=device)


class SimRail:
    """See :class:`engine.ports.Rail`."""

    def __init__(self, core: CellCore) -> None:
        self._c = core

    def state(self) -> RailState:
        """Carriage position and brakes."""
        c = self._c
        return RailState(c.carriage_position(), c.rail_brakes)

    def release_brakes(self) -> None:
        """Release; only while latched onto the rail anchor."""
        c = self._c
        _check_release(c, rail_part(c.rail_brakes))
        if c.rail_brakes:
            c.rail_brakes = False
            c.configure_motors()
            c.emit(RAIL, "brakes_released", "rail: brakes released",
                   position=c.carriage_position())

    def engage_brakes(self) -> None:
        """Engage the carriage brakes."""
        c = self._c
        if c.rail_brakes:
            return
        _engage(c, RAIL, "rail brakes", RAIL_ANCHOR)
        c.rail_brakes = True
        c.rail_hold = c.carriage_position()
        c.emit(RAIL, "brakes_engaged", f"rail: brakes engaged at {c.rail_hold:.4f} m",
               position=c.rail_hold)
        _after_engage(c, RAIL, RAIL_ANCHOR)


class SimTable:
    """See :class:`engine.ports.RotaryTable`."""

    def __init__(self, core: CellCore) -> None:
        self._c = core

    def state(self) -> TableState:
        """Angle, index and plungers."""
        return self._c.table_state()

    def retract_plungers(self) -> None:
        """Retract; only while latched onto the table handle."""
        c = self._c
        _check_release(c, table_part(c.table_plungers))
        if c.table_plungers:
            c.table_plungers = False
            c.configure_motors()
            c.emit(TABLE, "plungers_retracted", "table: plungers retracted",
                   angle=c.table_angle())

    def engage_plungers(self) -> None:
        """Engage; only at an index angle (InterlockError otherwise)."""
        c = self._c
        if c.table_plungers:
            return
        table = c.table_state()
        with c.refusals():
            check_engage_plungers(table, c.indices)
        angle = table.angle
        k, d = c.nearest_index(angle)
        _engage(c, TABLE, "table plungers", TABLE_HANDLE)
        target = angle + float(np.angle(np.exp(1j * (c.indices[k] - angle))))
        c.set_table(target)  # the plunger centres the table in the index hole
        c.table_plungers = True
        c.table_hold = target
        c.emit(TABLE, "plungers_engaged", f"table: plungers engaged at index {k}", index=k,
               offset=d)
        _after_engage(c, TABLE, TABLE_HANDLE)


class SimHexapod:
    """See :class:`engine.ports.Hexapod`."""

    def __init__(self, core: CellCore, name: str) -> None:
        self._c = core
        self.name = name

    def state(self) -> HexapodState:
        """Brakes, top-plate pose, leg lengths and the smallest limit margin."""
        c = self._c
        legs, margin = c.hexapod_margin(self.name)
        return HexapodState(self.name, c.hexapods[self.name].brakes,
                            c.world.base_pose(c.hexapods[self.name].bodies.plate), legs, margin)

    def release_brakes(self) -> None:
        """Release the leg brakes; only while latched onto this top plate."""
        c = self._c
        h = c.hexapods[self.name]
        _check_release(c, hexapod_part(self.name, h.brakes))
        if h.brakes:
            if h.brake_constraint is not None:
                c.world.remove_constraint(h.brake_constraint)
                h.brake_constraint = None
            h.brakes = False
            h.last_check = None
            c.configure_motors()
            c.emit(self.name, "brakes_released", f"{self.name}: leg brakes released")

    def engage_brakes(self) -> None:
        """Engage the leg brakes (DeviceFault if a brake does not engage)."""
        c = self._c
        h = c.hexapods[self.name]
        if h.brakes:
            return
        _engage(c, self.name, "leg brakes", self.name)
        h.brake_constraint = c.world.fix((h.bodies.plate, -1), None, c.plate2world(self.name),
                                         1e6)
        h.brakes = True
        legs, margin = c.hexapod_margin(self.name)
        c.emit(self.name, "brakes_engaged", f"{self.name}: leg brakes engaged (margin "
                                            f"{margin:.4f})", margin=margin,
               legs=legs.tolist())
        _after_engage(c, self.name, self.name)
