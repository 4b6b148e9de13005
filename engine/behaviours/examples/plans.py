"""Explicit hexapod plans X07 <-> X82 for a cell's hexapods (thesis 3.2.1, (3.23)).

The example behaviours do not need them: their ``reconfigure_hexapods`` states name the
workpiece (``to``), and the cell plans from its measured top plates when the state starts
(:class:`~engine.capabilities.HexapodPlanner`; the simulated and the fake cell both plan).
These plans are for tests and for behaviours that carry a plan as data (``plan_file`` /
``plan``): X07 is where the plates are, X82 each plate moved by a few millimetres, each change
A -> T0 -> B in the layout module's JSON form (:mod:`engine.fake.layouts`).
"""

from __future__ import annotations

from typing import Any

from ...fake.layouts import FakeLayouts
from ...ports import Cell


def synthetic_plans(cell: Cell) -> dict[str, Any]:
    """``{"plans": [X07 -> X82, X82 -> X07]}`` for ``cell``'s hexapods, X07 = where they are."""
    layouts = FakeLayouts({n: h.state().top_pose for n, h in cell.hexapods.items()})
    return {"plans": [layouts.document("X07", "X82"), layouts.document("X82", "X07")]}
