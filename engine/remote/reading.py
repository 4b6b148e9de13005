"""One read of every device, in one request when the cell is remote."""

from __future__ import annotations

from dataclasses import dataclass

from ..ports import ArmState, Cell, HexapodState, RailState, TableState, ToolChangerState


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
    """Read every device of ``cell`` once (a :class:`~engine.remote.RemoteCell` answers with one
    request to its server)."""
    from .client import RemoteCell

    if isinstance(cell, RemoteCell):
        return cell.read()
    return CellReading(time=float(cell.clock.now()), arm=cell.arm.state(),
                       tool_changer=cell.tool_changer.state(), rail=cell.rail.state(),
                       table=cell.table.state(),
                       hexapods={n: h.state() for n, h in cell.hexapods.items()},
                       leds={str(k): bool(v) for k, v in cell.wrist.leds().items()})
