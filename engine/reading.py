"""One read of every device state of a cell at one instant of cell time.

A view that shows the cell reads it with :func:`read_cell`: a cell that can answer in one go
(a :class:`~engine.capabilities.CellReader`, e.g. a cell served over the wire, which answers
with one request to its server) does; any other cell is read device by device.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from .capabilities import CellReader
from .ports import ArmState, Cell, HexapodState, RailState, TableState, ToolChangerState


@dataclass(frozen=True)
class CellReading:
    """The states of the devices at one instant of cell time.

    Attributes
    ----------
    time : float
        Cell clock [s].
    arm, tool_changer, rail, table
        The device states.
    hexapods : dict of str to HexapodState
    leds : dict of str to bool
        Wrist LEDs by input name.
    """

    time: float
    arm: ArmState
    tool_changer: ToolChangerState
    rail: RailState
    table: TableState
    hexapods: dict[str, HexapodState]
    leds: dict[str, bool]


def read_cell(cell: Cell) -> CellReading:
    """Read every device of ``cell`` once (one call of ``cell.read()`` when the cell is a
    :class:`~engine.capabilities.CellReader`)."""
    if isinstance(cell, CellReader):
        return cell.read()
    return read_devices(cell)


def read_devices(cell: Cell) -> CellReading:
    """Read every device of ``cell`` once, device by device."""
    return CellReading(time=float(cell.clock.now()), arm=cell.arm.state(),
                       tool_changer=cell.tool_changer.state(), rail=cell.rail.state(),
                       table=cell.table.state(),
                       hexapods={n: h.state() for n, h in cell.hexapods.items()},
                       leds={str(k): bool(v) for k, v in cell.wrist.leds().items()})


def _same_arrays(a: object, b: object) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return bool(np.array_equal(np.asarray(a), np.asarray(b)))
    return a == b


def same_state(a: CellReading, b: CellReading) -> bool:
    """True when two readings show the same device states (their times may differ)."""
    if a.leds != b.leds or a.tool_changer != b.tool_changer or a.rail != b.rail \
            or a.table != b.table or a.hexapods.keys() != b.hexapods.keys():
        return False
    pairs = [(a.arm, b.arm)] + [(a.hexapods[n], b.hexapods[n]) for n in a.hexapods]
    for x, y in pairs:
        for f in fields(x):
            if not _same_arrays(getattr(x, f.name), getattr(y, f.name)):
                return False
    return True
