"""Bring the cell back to a known safe state from whatever an interruption left.

A preempt, an abort, a fault or a killed process can stop the cell anywhere in a program: the
tool changer latched onto a tool or a passive part, brakes or plungers released, a top plate
between two layouts, a tool on the flange, the arm in a protective stop. :func:`survey` says
what is not safe and what will be done about it (or what a person must do); :func:`recover`
does it, step by step, through the ports — so every interlock of :mod:`engine.interlocks`
holds — and ends in the **known safe state**:

* the arm stopped, out of a protective stop and of hand guiding, air on;
* nothing latched: a passive part is braked where it is (the table at its nearest index)
  before the latch opens, and a tool is put back into its rack slot;
* every hexapod braked, its top plate at a pose of the installed layout (the nearest one,
  reached from where the plate is via T0, (3.23), when the cell plans its hexapods);
* the rail braked at a station (``status()["rail"]["stations"]``, the nearest one), the
  table's plungers engaged at an index;
* the arm at one of its rest configurations (``status()["arm"]["rest_q"]``: the start
  configuration the example skills were taught from, and the ready one), parked at the first
  when it is elsewhere; before a program (a tool to its slot, a table turn, a carry) the arm
  goes to its ready configuration (``ready_q``), where straight Cartesian programs start.

The order matters and is fixed (:data:`ORDER`): stopping and resetting first, then what is
latched (its brakes before the latch), then tools, then whatever is unbraked, then the plates,
then the arm to rest. After every step the cell is surveyed again, so a step that changed
more than it said, or a second interruption, is seen.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..capabilities import HexapodPlanner
from ..errors import DeviceError, InterlockError
from ..ports import Cell, MotionStatus, wait
from .moves import joint_move, pose_distance, withdraw
from .passive import APPROACH, carry_handle, move_rail, reconfigure_hexapods, turn_table
from .report import ProgramReport, ProgramRun
from .tools import place_tool

FloatArray = NDArray[np.float64]

#: Position [m] and angle [rad] within which a top plate is at a layout pose (the
#: reconfiguration's own final-error check).
AT_LAYOUT = (2e-3, 0.01)
#: How far [m] the carriage may be from a rail station and count as at it (the rail
#: program's own position tolerance).
STATION_TOLERANCE = 1e-3
#: Largest joint difference [rad] from a rest configuration that counts as at it.
REST_TOLERANCE = 0.02
#: Kinds of component that are passive parts (braked or plunged) the changer can hold.
PASSIVE = ("rail_anchor", "table_handle", "hexapod")


@dataclass(frozen=True)
class Finding:
    """One thing that is not in the safe state.

    Attributes
    ----------
    step : str
        The step of :data:`ORDER` that handles it.
    device : str
    what : str
        What is wrong, for the operator ("the tool changer is latched onto H2").
    action : str
        What recovery will do about it.
    person : str
        Non-empty when a person must act instead: exactly what.
    """

    step: str
    device: str
    what: str
    action: str
    person: str = ""

    def line(self) -> str:
        """One line: what is wrong and what will be done (or what a person must do)."""
        todo = f"A PERSON MUST: {self.person}" if self.person else self.action
        return f"{self.what} -> {todo}"


def _attached_kind(cell: Cell, attached: str) -> str:
    kinds = {c.name: c.kind for c in cell.components()}
    return str(kinds.get(attached, "tool"))


def _planner(cell: Cell, planner: HexapodPlanner | None) -> HexapodPlanner | None:
    return planner if planner is not None else (
        cell if isinstance(cell, HexapodPlanner) else None)


def _nearest_layout(cell: Cell, planner: HexapodPlanner | None) -> tuple[str, float, bool]:
    """The layout workpiece nearest the plates (largest plate distance [m]) and whether every
    plate is at it; ``("", inf, True)`` without a planner (nothing to compare with)."""
    if planner is None or not cell.hexapods:
        return "", float("inf"), True
    tops = {n: h.state().top_pose for n, h in cell.hexapods.items()}
    best, worst_best, at = "", float("inf"), False
    for workpiece, poses in planner.layout_poses().items():
        gaps = [pose_distance(tops[n], p) for n, p in poses.items() if n in tops]
        worst = max(d for d, _ in gaps)
        if worst < worst_best:
            best, worst_best = workpiece, worst
            at = all(d <= AT_LAYOUT[0] and a <= AT_LAYOUT[1] for d, a in gaps)
    return best, worst_best, at


def _nearest_station(cell: Cell) -> float | None:
    """The rail station (``status()["rail"]["stations"]``) nearest the carriage, or None."""
    stations = cell.status().get("rail", {}).get("stations")
    if not stations:
        return None
    x = cell.rail.state().position
    return float(min(stations, key=lambda s: abs(float(s) - x)))


def _ready_q(cell: Cell) -> FloatArray | None:
    q = cell.status().get("arm", {}).get("ready_q")
    return None if q is None else np.asarray(q, dtype=np.float64)


def _rest_qs(cell: Cell) -> list[FloatArray]:
    """The arm's rest configurations (``status()["arm"]["rest_q"]``; the first is where
    recovery parks it), none when the cell does not say."""
    return [np.asarray(q, dtype=np.float64)
            for q in cell.status().get("arm", {}).get("rest_q", [])]


def _at_rest(cell: Cell) -> bool:
    """Whether the arm is at one of its rest configurations (True when it has none)."""
    q = cell.arm.state().q
    rests = _rest_qs(cell)
    return not rests or any(float(np.max(np.abs(r - q))) <= REST_TOLERANCE for r in rests)


def survey(cell: Cell, planner: HexapodPlanner | None = None) -> list[Finding]:
    """Everything that is not in the safe state (module docstring), in the order it will be
    handled; empty when the cell is safe.

    ``planner`` knows the layout and plans the plates (default: ``cell`` itself when it is a
    :class:`~engine.capabilities.HexapodPlanner`; a program runner's view of a cell is not).
    """
    planner = _planner(cell, planner)
    out: list[Finding] = []
    arm = cell.arm.state()
    if arm.moving:
        out.append(Finding("stop", "arm", "the arm is moving", "stop it and hold"))
    if arm.protective_stop:
        out.append(Finding("reset", "arm", f"protective stop active ({arm.protective_stop})",
                           "reset the protective stop (its cause must be gone: an interrupted "
                           "program, a fault that was injected or cleared)"))
    if arm.gravity_compensation:
        out.append(Finding("guiding", "arm", "hand guiding is on", "switch hand guiding off"))
    tc = cell.tool_changer.state()
    if not tc.air:
        out.append(Finding("air", "tool_changer", "the tool changer's air is off",
                           "switch the air on"))
    gripper = cell.gripper.state()
    if gripper.holding:
        out.append(Finding("gripper", "gripper", f"the gripper holds {gripper.holding}",
                           f"open the gripper where it is; check that {gripper.holding} is back "
                           "on its trolley before the next run"))
    if tc.attached:
        kind = _attached_kind(cell, tc.attached)
        if kind in PASSIVE:
            out.append(Finding("passive", "tool_changer",
                               f"the tool changer is latched onto {tc.attached} ({kind})",
                               f"engage {tc.attached}'s brakes where it is"
                               f"{' (at the nearest index)' if kind == 'table_handle' else ''}, "
                               "unlatch and withdraw"))
        elif kind == "tool":
            out.append(Finding("tool", "tool_changer", f"{tc.attached} is on the flange",
                               f"put {tc.attached} back into its rack slot"))
        else:
            out.append(Finding("passive", "tool_changer",
                               f"the tool changer is latched onto {tc.attached} ({kind})",
                               "unlatch and withdraw"))
    elif tc.locked:
        out.append(Finding("latch", "tool_changer", "the latch is closed on nothing",
                           "open the latch"))
    tools = cell.status().get("tools", {})
    for name, st in sorted(tools.items()):
        if not st.get("docked", True) and name != tc.attached:
            out.append(Finding("tool", name, f"{name} is neither on the flange nor in its slot",
                               "", person=f"put {name} back into its rack slot by hand, then "
                                          "run `cell recover` again"))
    attached_kind = _attached_kind(cell, tc.attached) if tc.attached else ""
    rail = cell.rail.state()
    if not rail.brakes_engaged and attached_kind != "rail_anchor":
        out.append(Finding("brakes", "rail", "the rail's brakes are released",
                           "engage them where the carriage is"))
    station = _nearest_station(cell)
    if station is not None and abs(station - rail.position) > STATION_TOLERANCE:
        out.append(Finding("rail", "rail", f"the rail carriage is between stations (at "
                                           f"{rail.position:.3f} m)",
                           f"push it to the nearest station, {station:.3f} m"))
    table = cell.table.state()
    if not table.plungers_engaged and attached_kind != "table_handle":
        where = (f"at index {table.index}" if table.index is not None
                 else f"between indices ({table.angle:.3f} rad)")
        out.append(Finding("table", "table", f"the table's plungers are retracted, {where}",
                           "engage them" if table.index is not None else
                           "turn the table to its nearest index through the handle and engage "
                           "the plungers"))
    elif table.index is None and attached_kind != "table_handle":
        out.append(Finding("table", "table", f"the table is between indices "
                                             f"({table.angle:.3f} rad)",
                           "turn it to its nearest index through the handle"))
    for name, h in sorted(cell.hexapods.items()):
        if not h.state().brakes_engaged and tc.attached != name:
            out.append(Finding("brakes", name, f"{name}'s brakes are released",
                               "engage them where the top plate is"))
    workpiece, gap, at = _nearest_layout(cell, planner)
    if not at:
        out.append(Finding("plates", "hexapods",
                           f"the top plates are not at a pose of the layout (up to "
                           f"{gap * 1e3:.1f} mm from {workpiece}'s)",
                           f"carry them to {workpiece}'s layout from where they are, via the "
                           "neutral pose (3.23)"))
    if not _at_rest(cell):
        out.append(Finding("park", "arm", "the arm is away from its rest configurations (a "
                                          "program there would start from an odd pose)",
                           "move it to its start configuration (joint space)"))
    steps = list(ORDER)
    return sorted(out, key=lambda f: steps.index(f.step))


# ------------------------------------------------------------------ the steps
def _stop(cell: Cell, planner: HexapodPlanner | None = None) -> None:
    cell.arm.stop()


def _reset(cell: Cell, planner: HexapodPlanner | None = None) -> None:
    cell.arm.reset_protective_stop()


def _guiding(cell: Cell, planner: HexapodPlanner | None = None) -> None:
    cell.arm.set_gravity_compensation(False)


def _air(cell: Cell, planner: HexapodPlanner | None = None) -> None:
    cell.tool_changer.set_air(True)


def _gripper(cell: Cell, planner: HexapodPlanner | None = None) -> None:
    motion = cell.gripper.open()
    if wait(motion, cell.clock, 5.0) is not MotionStatus.SUCCEEDED:
        raise motion.error or DeviceError("gripper: did not open", device="gripper")


def _to_nearest_index(cell: Cell) -> None:
    """With the changer latched onto the handle and the plungers retracted: carry the handle
    to the nearest index (minimum-jerk angle, about the table axis)."""
    st = cell.status().get("table", {})
    angles = np.asarray(st.get("index_angles", []), dtype=np.float64)
    if angles.size == 0:
        return
    angle = cell.table.state().angle
    target = float(angles[int(np.argmin(np.abs(angles - angle)))])
    delta = target - angle
    if abs(delta) < 1e-4:
        return
    centre = np.asarray(st.get("centre", [0.0, 0.0, 0.0]), dtype=np.float64)
    axis = np.asarray(st.get("axis", [0.0, 0.0, 1.0]), dtype=np.float64)
    carry_handle(cell, centre, axis / np.linalg.norm(axis), delta, 0.3,
                 "turn the table to its nearest index")


def _passive(cell: Cell, planner: HexapodPlanner | None = None) -> None:
    tc = cell.tool_changer
    attached = tc.state().attached
    kind = _attached_kind(cell, attached)
    if kind == "rail_anchor" and not cell.rail.state().brakes_engaged:
        cell.rail.engage_brakes()
    elif kind == "table_handle" and not cell.table.state().plungers_engaged:
        _to_nearest_index(cell)
        cell.table.engage_plungers()
    elif kind == "hexapod" and not cell.hexapods[attached].state().brakes_engaged:
        cell.hexapods[attached].engage_brakes()
    tc.unlock()
    withdraw(cell, APPROACH, f"withdraw from {attached}")


def _tool(cell: Cell, planner: HexapodPlanner | None = None) -> None:
    attached = cell.tool_changer.state().attached
    if attached:
        _ready(cell)
        place_tool(cell, attached)


def _latch(cell: Cell, planner: HexapodPlanner | None = None) -> None:
    cell.tool_changer.unlock()


def _brakes(cell: Cell, planner: HexapodPlanner | None = None) -> None:
    if not cell.rail.state().brakes_engaged and cell.tool_changer.state().attached == "":
        cell.rail.engage_brakes()
    for h in cell.hexapods.values():
        if not h.state().brakes_engaged:
            h.engage_brakes()


def _rail(cell: Cell, planner: HexapodPlanner | None = None) -> None:
    station = _nearest_station(cell)
    if station is not None:
        _ready(cell)
        move_rail(cell, station)


def _table(cell: Cell, planner: HexapodPlanner | None = None) -> None:
    """Plungers in at the index the table is at; between indices, latch onto the handle,
    turn to the nearest index and engage there (:func:`~engine.programs.turn_table`)."""
    table = cell.table.state()
    if table.index is not None:
        cell.table.engage_plungers()
        return
    angles = np.asarray(cell.status().get("table", {}).get("index_angles", []),
                        dtype=np.float64)
    if angles.size:
        _ready(cell)
        turn_table(cell, int(np.argmin(np.abs(angles - table.angle))))


def _plates(cell: Cell, planner: HexapodPlanner | None = None) -> None:
    if planner is None:
        return
    workpiece, _, _ = _nearest_layout(cell, planner)
    plan = planner.plan_hexapods(workpiece).plan
    if plan:
        _ready(cell)
        reconfigure_hexapods(cell, plan)
    planner.set_workpiece(workpiece)


def _park(cell: Cell, planner: HexapodPlanner | None = None) -> None:
    rests = _rest_qs(cell)
    if rests:
        joint_move(cell, rests[0])


def _ready(cell: Cell, planner: HexapodPlanner | None = None) -> None:
    q1 = _ready_q(cell)
    if q1 is not None:
        joint_move(cell, q1)


#: Step name -> what it does (with the planner), in the order recovery takes them.
ORDER: Mapping[str, Callable[[Cell, HexapodPlanner | None], None]] = {
    "stop": _stop, "reset": _reset, "guiding": _guiding, "air": _air, "gripper": _gripper,
    "passive": _passive, "tool": _tool, "latch": _latch, "brakes": _brakes, "rail": _rail,
    "table": _table,
    "plates": _plates, "park": _park}
#: Most steps one recovery takes before it gives up (a step that does not fix what it found).
MAX_STEPS = 20


def recover(cell: Cell, *, planner: HexapodPlanner | None = None,
            report: ProgramReport | None = None,
            on_finding: Callable[[Finding], None] | None = None) -> ProgramReport:
    """Bring ``cell`` to the safe state (module docstring), one finding at a time.

    Parameters
    ----------
    cell : Cell
    planner : HexapodPlanner, optional
        Knows the layout and plans the plates (see :func:`survey`).
    report : ProgramReport, optional
        Filled in as recovery runs: a step per finding handled, named by its line.
    on_finding : callable, optional
        Told each finding before it is handled (progress for the operator).

    Returns
    -------
    ProgramReport
        ``ok`` when the cell ended safe.

    Raises
    ------
    DeviceError
        When a step fails (the cell is safe-stopped, as every program does; run recovery
        again once the cause is gone).
    InterlockError
        When a person must act first (the finding's ``person``), naming what.
    """
    run = ProgramRun(cell, "recover", report)
    planner = _planner(cell, planner)
    for _ in range(MAX_STEPS):
        findings = survey(cell, planner)
        if not findings:
            return run.done()
        person = [f for f in findings if f.person]
        first = findings[0]
        if first.person or (person and all(f.person for f in findings)):
            raise InterlockError("recover: " + "; ".join(f.person for f in person),
                                 device=person[0].device)
        if on_finding is not None:
            on_finding(first)
        with run.step(first.line()):
            ORDER[first.step](cell, planner)
        again = [f for f in survey(cell, planner)
                 if (f.step, f.device) == (first.step, first.device)]
        if again:
            raise DeviceError(f"recover: {first.what} is still so after '{first.action}'",
                              device=first.device)
    raise DeviceError(f"recover: the cell is not safe after {MAX_STEPS} steps: "
                      f"{[f.line() for f in survey(cell, planner)]}", device="cell")
