"""The ``recover`` state: the cell back to its safe state (:mod:`engine.programs.recovery`).

Run step-wise like every program state, so a preempt stops it at its next tick through the
program's own clean-up; a second ``cell recover`` continues from wherever that left the cell.
The program's report (one step per finding handled) is journalled when it ends. When a person
must act first, the state fails with exactly what (the finding's ``person``).

Outcomes: ``done`` (the cell is safe), ``failed``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, ClassVar

from ... import programs
from ...capabilities import HexapodPlanner
from ...ports import Cell
from ..state import ArgSpec, Context
from ._base import ProgramState


class Recover(ProgramState):
    """Bring the cell to its safe state (:func:`engine.programs.recover`); no arguments.

    Outcomes: ``done`` (the cell is safe), ``failed`` (a step failed, or a person must act:
    the reason says what).
    """

    ARGS: ClassVar[dict[str, ArgSpec]] = {}

    def program(self, ctx: Context) -> Callable[[Cell], Any]:
        # The runner hands the program its own view of the cell; the layout and the planning
        # are the run's cell's (a HexapodPlanner, when it plans).
        planner = ctx.cell if isinstance(ctx.cell, HexapodPlanner) else None
        return lambda cell: programs.recover(cell, planner=planner)
