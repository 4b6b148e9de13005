"""Passive hardware moved by the robot: rail, rotary table, hexapods (thesis 2.1.4).

Brakes and plungers release only while the tool changer is latched onto that part and the arm
is still (interlock 1). Releasing makes the cell step full dynamics (:mod:`sim.cell.core`).
Engaging while the arm still moves the part is a drag: the brakes engage and the motion ends in
a protective stop. ``brake_fails`` leaves the part free (the arm keeps holding it) and raises
:class:`~engine.errors.DeviceFault`.
"""

from __future__ import annotations

import numpy as np

from engine.errors import DeviceFault
from engine.ports import HexapodState, RailState, TableState

from ..core import RAIL, RAIL_ANCHOR, TABLE, TABLE_HANDLE, CellCore


def _check_latched(c: CellCore, device: str, coupling: str, what: str) -> None:
    if not (c.locked and c.attached == coupling):
        held = f"latched onto {c.attached}" if c.attached else "holding nothing"
        raise c.refuse(device, f"{device}: {what} stay engaged: the tool changer must be "
                               f"latched onto {coupling} first (it is {held})")
    if c.moving:
        raise c.refuse(device, f"{device}: cannot release the {what} while the arm moves")
    if c.pstop:
        raise c.refuse(device, f"{device}: protective stop active ({c.pstop}); reset it first")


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
        _check_latched(c, RAIL, RAIL_ANCHOR, "rail brakes")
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
        c = self._c
        angle = c.table_angle()
        k, d = c.nearest_index(angle)
        return TableState(angle, k if d <= c.index_tol else None, c.table_plungers)

    def retract_plungers(self) -> None:
        """Retract; only while latched onto the table handle."""
        c = self._c
        _check_latched(c, TABLE, TABLE_HANDLE, "table plungers")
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
        angle = c.table_angle()
        k, d = c.nearest_index(angle)
        if d > c.index_tol:
            raise c.refuse(TABLE, f"table: at {np.degrees(angle):.2f} deg, {np.degrees(d):.2f} "
                                  f"deg from the nearest index {k} "
                                  f"({np.degrees(c.indices[k]):.1f} deg; tolerance "
                                  f"{np.degrees(c.index_tol):.2f} deg): the plungers cannot "
                                  f"engage between indices")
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
        _check_latched(c, self.name, self.name, "leg brakes")
        h = c.hexapods[self.name]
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
