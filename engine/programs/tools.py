"""Tool exchange and calibration by guidance (thesis 2.1.3, 3.2)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from ..errors import BadInput, InterlockError, NotFound
from ..ports import Cell
from .moves import (
    approach,
    check_arm_ready,
    find_component,
    free_tool_changer,
    latch,
    pose_distance,
    withdraw,
)
from .report import ProgramReport, ProgramRun

FloatArray = NDArray[np.float64]

#: Stores a component frame: ``(name, pose (7,) in the world frame)``.
FrameWriter = Callable[[str, FloatArray], None]
APPROACH = 0.08
DOCK_TOLERANCE = 5e-3      # m between a placed tool and its slot
#: Component kinds the tool changer can latch onto (rack slots and stations are places).
LATCHABLE = ("tool", "rail_anchor", "table_handle", "hexapod", "fixture", "trolley")


def pick_tool(cell: Cell, tool: str, *, approach_distance: float = APPROACH,
              report: ProgramReport | None = None) -> ProgramReport:
    """Take ``tool`` from its rack slot: approach its coupling, lock, verify, withdraw.

    Refused (InterlockError) when the tool changer already holds something else.
    """
    run = ProgramRun(cell, "pick_tool", report)
    comp = find_component(cell, kind="tool", name=tool)
    check_arm_ready(cell, "pick_tool")
    if cell.tool_changer.state().attached == tool:
        return run.done()
    docked = cell.status().get("tools", {}).get(tool, {}).get("docked", True)
    if not docked:
        raise InterlockError(f"pick_tool: {tool} is not docked in its rack slot; `cell recover` "
                             f"puts it back (or says what to do by hand)",
                             device="tool_changer")
    with run.step("prepare tool changer"):
        free_tool_changer(cell, "pick_tool")
    with run.step(f"approach {tool}"):
        approach(cell, comp.coupling, approach_distance, f"approach {tool}")
    with run.step("lock"):
        latch(cell, tool)
    with run.step("withdraw"):
        withdraw(cell, approach_distance)
    return run.done()


def slot_of(cell: Cell, tool: str) -> str:
    """Rack slot of ``tool``: ``status()["tools"][tool]["slot"]``, else the only rack slot
    with no tool docked in it (NotFound when that is ambiguous)."""
    slot = cell.status().get("tools", {}).get(tool, {}).get("slot", "")
    if slot:
        return str(slot)
    comps = cell.components()
    tools = [c for c in comps if c.kind == "tool" and c.name != tool]
    free = [c.name for c in comps if c.kind == "rack_slot"
            and all(pose_distance(c.coupling, t.coupling)[0] > DOCK_TOLERANCE for t in tools)]
    if len(free) != 1:
        raise NotFound(f"place_tool: cannot tell which rack slot belongs to {tool}; free slots: "
                       f"{free}")
    return free[0]


def place_tool(cell: Cell, tool: str, *, approach_distance: float = APPROACH,
               report: ProgramReport | None = None) -> ProgramReport:
    """Put the mounted ``tool`` back into its rack slot: approach, unlock, withdraw."""
    run = ProgramRun(cell, "place_tool", report)
    check_arm_ready(cell, "place_tool")
    attached = cell.tool_changer.state().attached
    if attached != tool:
        raise InterlockError(f"place_tool: {tool} is not mounted (the tool changer holds "
                             f"{attached or 'nothing'})", device="tool_changer")
    slot = find_component(cell, kind="rack_slot", name=slot_of(cell, tool))
    with run.step(f"approach {slot.name}"):
        if not cell.tool_changer.state().air:
            cell.tool_changer.set_air(True)
        approach(cell, slot.coupling, approach_distance, f"approach {slot.name}")
    with run.step("unlock"):
        cell.tool_changer.unlock()
        placed = find_component(cell, kind="tool", name=tool).coupling
        run.check("docking offset", pose_distance(placed, slot.coupling)[0], DOCK_TOLERANCE,
                  "m", device="tool_changer")
    with run.step("withdraw"):
        withdraw(cell, approach_distance)
    return run.done()


def calibrate_component(cell: Cell, name: str, *, unlatch: bool = True,
                        report: ProgramReport | None = None,
                        store_frame: FrameWriter | None = None) -> ProgramReport:
    """Calibration by guidance (thesis 3.2): with the flange guided onto ``name``'s coupling,
    lock the tool changer (which pulls the flange into the exact pose), read the flange pose and
    store it as ``name``'s frame; then unlock when ``unlatch``.

    The arm may be in gravity compensation (the operator guided it there). Checks: how far the
    latch pulled the flange and how much the stored frame changed.

    Parameters
    ----------
    cell : Cell
    name : str
        Component (one of the :data:`LATCHABLE` kinds).
    unlatch : bool
        Unlock the tool changer at the end.
    report : ProgramReport, optional
        Filled in as the program runs.
    store_frame : callable, optional
        ``store_frame(name, pose)`` stores the frame, pose (7,) in the world frame; default
        ``cell.frames.set``. :func:`engine.operations.frames.calibrate_by_guidance` passes one
        that writes the versioned store first and then the cell.
    """
    run = ProgramRun(cell, "calibrate_component", report)
    kinds = {c.name: c.kind for c in cell.components()}
    if name not in kinds:
        raise NotFound(f"calibrate_component: no component {name!r}; known: {sorted(kinds)}")
    if kinds[name] not in LATCHABLE:
        raise BadInput(f"calibrate_component: {name} is a {kinds[name]}, which the tool changer "
                       f"cannot latch onto; calibrate one of the kinds {list(LATCHABLE)}")
    if cell.arm.state().protective_stop:
        raise InterlockError("calibrate_component: protective stop active; reset it first "
                             "(`cell recover` does)",
                             device="arm")
    with run.step("prepare tool changer"):
        free_tool_changer(cell, "calibrate_component")
    with run.step(f"latch onto {name}"):
        before = cell.arm.state().tool_pose
        latch(cell, name)
    with run.step("read flange pose"):
        pose = cell.arm.state().tool_pose
        run.check("latch pull", pose_distance(before, pose)[0], 0.01, "m", required=False)
    with run.step("store frame"):
        old = cell.frames.get(name) if name in cell.frames.names() else None
        (cell.frames.set if store_frame is None else store_frame)(name, pose)
        if old is not None:
            change = pose_distance(old, pose)[0]
            run.check("frame change", change, np.inf, "m", required=False)
    if unlatch:
        with run.step("unlatch"):
            cell.tool_changer.unlock()
    return run.done()
