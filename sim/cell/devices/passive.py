"""Passive hardware moved by the robot: rail, rotary table, hexapods (thesis 2.1.4).

Thin views over the part models (:mod:`sim.cell.parts`). Brakes and plungers release and
engage as :mod:`engine.interlocks` allows (rules 1 and 8). Releasing makes the cell step full
dynamics (:mod:`sim.cell.stepper`). Engaging while the arm still moves the part is a drag: the
brakes engage and the motion ends in a protective stop. ``brake_fails`` leaves the part free
(the arm keeps holding it) and raises :class:`~engine.errors.DeviceFault`.
"""

from __future__ import annotations

from engine.errors import DeviceFault
from engine.interlocks import RAIL, TABLE, check_engage_plungers, check_release
from engine.ports import HexapodState, RailState, TableState

from ..core import CellCore
from ..parts import BrakedPart


def _check_release(c: CellCore, part: BrakedPart) -> None:
    with c.refusals():
        check_release(part.passive_part(), c.latch.state(), c.arm_state())


def _engage(c: CellCore, device: str, what: str) -> None:
    """Fault check before engaging; raises DeviceFault for ``brake_fails``."""
    if c.faults.take("brake_fails", device):
        c.emit(device, "fault", f"{device}: the {what} did not engage (injected brake_fails)",
               "error", fault="brake_fails")
        raise DeviceFault(f"{device}: the {what} did not engage; the part is free: keep it "
                          f"latched (the arm holds it) and engage again", device=device)


def _after_engage(c: CellCore, part: BrakedPart) -> None:
    """A motion still moving the just-braked part is a drag (protective stop)."""
    if c.dynamic:
        c.configure_motors()
    if c.moving and c.latch.locked and c.latch.part is part:
        c.protective_stop(f"{part.device}: engaged while the arm was still moving it; the arm "
                          f"would drag a braked part", device=part.device)


class SimRail:
    """See :class:`engine.ports.Rail`; a view of :class:`~sim.cell.parts.RailModel`."""

    def __init__(self, core: CellCore) -> None:
        self._c = core
        self._rail = core.parts.rail

    def state(self) -> RailState:
        """Carriage position and brakes."""
        return RailState(self._rail.position(), self._rail.engaged)

    def release_brakes(self) -> None:
        """Release; only while latched onto the rail anchor."""
        c, rail = self._c, self._rail
        _check_release(c, rail)
        if rail.engaged:
            rail.release()
            c.configure_motors()
            c.emit(RAIL, "brakes_released", "rail: brakes released", position=rail.position())

    def engage_brakes(self) -> None:
        """Engage the carriage brakes."""
        c, rail = self._c, self._rail
        if rail.engaged:
            return
        _engage(c, RAIL, "rail brakes")
        rail.engage()
        c.emit(RAIL, "brakes_engaged", f"rail: brakes engaged at {rail.hold:.4f} m",
               position=rail.hold)
        _after_engage(c, rail)


class SimTable:
    """See :class:`engine.ports.RotaryTable`; a view of :class:`~sim.cell.parts.TableModel`."""

    def __init__(self, core: CellCore) -> None:
        self._c = core
        self._table = core.parts.table

    def state(self) -> TableState:
        """Angle, index and plungers."""
        return self._table.state()

    def retract_plungers(self) -> None:
        """Retract; only while latched onto the table handle."""
        c, table = self._c, self._table
        _check_release(c, table)
        if table.engaged:
            table.release()
            c.configure_motors()
            c.emit(TABLE, "plungers_retracted", "table: plungers retracted", angle=table.angle())

    def engage_plungers(self) -> None:
        """Engage; only at an index angle (InterlockError otherwise); the plunger centres the
        table in the index hole."""
        c, table = self._c, self._table
        if table.engaged:
            return
        st = table.state()
        with c.refusals():
            check_engage_plungers(st, table.indices)
        k, d = table.nearest_index(st.angle)
        _engage(c, TABLE, "table plungers")
        table.engage()
        c.emit(TABLE, "plungers_engaged", f"table: plungers engaged at index {k}", index=k,
               offset=d)
        _after_engage(c, table)


class SimHexapod:
    """See :class:`engine.ports.Hexapod`; a view of :class:`~sim.cell.parts.HexapodModel`."""

    def __init__(self, core: CellCore, name: str) -> None:
        self._c = core
        self._hexapod = core.parts.hexapods[name]
        self.name = name

    def state(self) -> HexapodState:
        """Brakes, top-plate pose, leg lengths and the smallest limit margin."""
        return self._hexapod.state()

    def release_brakes(self) -> None:
        """Release the leg brakes; only while latched onto this top plate."""
        c, h = self._c, self._hexapod
        _check_release(c, h)
        if h.engaged:
            h.release()
            c.configure_motors()
            c.emit(self.name, "brakes_released", f"{self.name}: leg brakes released")

    def engage_brakes(self) -> None:
        """Engage the leg brakes (DeviceFault if a brake does not engage)."""
        c, h = self._c, self._hexapod
        if h.engaged:
            return
        _engage(c, self.name, "leg brakes")
        h.engage()
        legs, margin = h.margin()
        c.emit(self.name, "brakes_engaged", f"{self.name}: leg brakes engaged (margin "
                                            f"{margin:.4f})", margin=margin, legs=legs.tolist())
        _after_engage(c, h)
