"""A cell seen through another clock: every device as it is, time from a clock of the caller's.

Programs run step by step by a behaviour state wait on a clock that yields to the state
(:mod:`engine.behaviours.library._runner`); a layout search records the joint positions every
time the executor lets time pass (:mod:`engine.operations.search`). Both hand the code they run
a :class:`ClockedCell`: an explicit :class:`~engine.ports.Cell` (no attribute forwarding), so
mypy checks it and nothing but the ports reaches through it.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from .events import DeviceEvent
from .ports import (
    Arm,
    Cell,
    Clock,
    Component,
    ComponentFrames,
    Gripper,
    Hexapod,
    Rail,
    RotaryTable,
    Screwdriver,
    ToolChanger,
    WristInputs,
)


class ClockedCell:
    """``cell`` with ``clock`` in place of its own (implements :class:`~engine.ports.Cell`).

    Parameters
    ----------
    cell : Cell
        The cell whose devices are used.
    clock : Clock
        The clock code running on this view waits on; it must let ``cell``'s time pass when
        slept on (e.g. by sleeping on ``cell.clock``).
    """

    def __init__(self, cell: Cell, clock: Clock) -> None:
        self._cell = cell
        self._clock = clock

    @property
    def name(self) -> str:
        return self._cell.name

    @property
    def clock(self) -> Clock:
        return self._clock

    @property
    def arm(self) -> Arm:
        return self._cell.arm

    @property
    def tool_changer(self) -> ToolChanger:
        return self._cell.tool_changer

    @property
    def gripper(self) -> Gripper:
        return self._cell.gripper

    @property
    def screwdriver(self) -> Screwdriver:
        return self._cell.screwdriver

    @property
    def hexapods(self) -> Mapping[str, Hexapod]:
        return self._cell.hexapods

    @property
    def rail(self) -> Rail:
        return self._cell.rail

    @property
    def table(self) -> RotaryTable:
        return self._cell.table

    @property
    def wrist(self) -> WristInputs:
        return self._cell.wrist

    @property
    def frames(self) -> ComponentFrames:
        return self._cell.frames

    def components(self) -> list[Component]:
        return self._cell.components()

    def drain_events(self) -> list[DeviceEvent]:
        return self._cell.drain_events()

    def safe_stop(self) -> None:
        self._cell.safe_stop()

    def status(self) -> dict[str, Any]:
        return self._cell.status()


def _conforms(view: ClockedCell) -> Cell:
    return view      # mypy: a ClockedCell is a Cell
