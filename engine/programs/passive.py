"""Reconfiguration of the passive hardware by the robot (thesis 2.1.4, 3.2, Fig. 2.10).

Each program is the thesis's seven-step recipe: approach the part's coupling, latch, release
its brakes (plungers), move, engage, unlatch, withdraw. They use only :mod:`engine.ports`, so
the real cell, the simulation and the fake run the same code.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np
from numpy.typing import ArrayLike, NDArray

from skills.ptp import minimum_jerk
from skills.rotations import quaternion_from_compact_axis_angle, quaternion_multiply

from ..errors import BadInput, NotFound
from ..ports import Cell, Hexapod
from .moves import (
    approach,
    check_arm_ready,
    compose_poses,
    find_component,
    follow_poses,
    free_tool_changer,
    invert_pose,
    latch,
    move_linear,
    pose_distance,
    sample_times,
    withdraw,
)
from .report import ProgramReport, ProgramRun

FloatArray = NDArray[np.float64]
APPROACH = 0.08     # m in front of a coupling


def _vec(value: object, n: int, default: list[float]) -> FloatArray:
    arr = np.asarray(default if value is None else value, dtype=np.float64)
    return arr if arr.shape == (n,) else np.asarray(default, dtype=np.float64)


def move_rail(cell: Cell, position: float, *, speed: float = 0.1, tolerance: float = 1e-3,
              approach_distance: float = APPROACH, report: ProgramReport | None = None,
              coupling: ArrayLike | None = None, program: str = "move_rail"
              ) -> ProgramReport:
    """Push the robot's base along the passive rail to ``position`` [m] (thesis 3.2, 1-7).

    The rail axis and range come from ``cell.status()["rail"]`` (``axis``, ``range``; world x
    and unbounded when absent). Latched to the fixed anchor with the brakes released, the
    flange is commanded by ``-(position - current)`` along the axis, which slides the base by
    the opposite amount (the Cartesian targets are relative to the base at the start of the
    motion, see ``tests/cell_contract/README.md``).

    Parameters
    ----------
    position : float
        Target carriage position [m].
    speed : float
        Peak base speed [m/s] of the minimum-jerk push.
    tolerance : float
        Largest accepted final position error [m] (a check; DeviceFault beyond).
    report : ProgramReport, optional
        Filled in place (useful after a failure); a new one otherwise.
    coupling : array-like, shape (7,), optional
        Where the flange latches (world frame); the anchor's component frame by default, the
        taught holding pose for a taught program (:mod:`engine.programs.taught`).
    program : str
        The program's name in the report and in its errors.
    """
    run = ProgramRun(cell, program, report)
    st = cell.status().get("rail", {})
    lo, hi = st.get("range", (-np.inf, np.inf))
    axis = _vec(st.get("axis"), 3, [1.0, 0.0, 0.0])
    if not np.isfinite(position) or not lo <= position <= hi:
        raise BadInput(f"{program}: target {position} m is outside the rail range "
                       f"[{lo}, {hi}] m")
    check_arm_ready(cell, program)
    anchor = find_component(cell, kind="rail_anchor")
    target = anchor.coupling if coupling is None else np.asarray(coupling, dtype=np.float64)
    delta = float(position) - cell.rail.state().position
    with run.step("prepare tool changer"):
        free_tool_changer(cell, program)
    if abs(delta) > tolerance:
        with run.step("approach anchor"):
            approach(cell, target, approach_distance, "approach anchor")
        with run.step("latch"):
            latch(cell, anchor.name)
        with run.step("release brakes"):
            cell.rail.release_brakes()
        with run.step("push base"):
            goal = cell.arm.state().tool_pose
            goal[:3] -= delta * axis
            move_linear(cell, goal, "push base", speed=speed)
        with run.step("engage brakes"):
            cell.rail.engage_brakes()
            err = abs(cell.rail.state().position - position)
            run.check("rail position error", err, tolerance, "m", device="rail")
        with run.step("unlatch"):
            cell.tool_changer.unlock()
        with run.step("withdraw"):
            withdraw(cell, approach_distance)
    else:
        run.check("rail position error", abs(delta), tolerance, "m", device="rail")
    return run.done()


def rotated_about(pose: FloatArray, centre: FloatArray, axis: FloatArray,
                   angles: FloatArray) -> FloatArray:
    """``pose`` (7,) rotated about the line (``centre``, unit ``axis``) by ``angles`` (K,) [rad];
    returns poses (K, 7)."""
    rot = quaternion_from_compact_axis_angle(angles[:, None] * axis[None, :])      # (K, 4)
    unit = np.concatenate([np.zeros((angles.size, 3)), rot], axis=1)
    rel = np.concatenate([pose[:3] - centre, [1.0, 0.0, 0.0, 0.0]])
    moved = compose_poses(unit, rel)
    quat = quaternion_multiply(rot, np.broadcast_to(pose[3:], rot.shape))
    return np.concatenate([moved[:, :3] + centre, quat], axis=1)


def carry_handle(cell: Cell, centre: FloatArray, axis: FloatArray, delta: float, speed: float,
                 what: str) -> None:
    """With the changer latched onto the table handle and the plungers retracted: carry the
    handle by ``delta`` [rad] about the line (``centre``, unit ``axis``) with a minimum-jerk
    angle profile whose peak speed is ``speed`` [rad/s]."""
    duration = max(1.0, 1.875 * abs(delta) / speed)
    t = sample_times(duration)
    s = minimum_jerk([0.0], [1.0], duration, t).y[:, 0]
    follow_poses(cell, t, rotated_about(cell.arm.state().tool_pose, centre, axis, delta * s),
                 what)


def turn_table(cell: Cell, index: int, *, speed: float = 0.5, tolerance: float = 0.01,
               approach_distance: float = APPROACH, report: ProgramReport | None = None,
               coupling: ArrayLike | None = None, program: str = "turn_table"
               ) -> ProgramReport:
    """Turn the passive rotary table to index ``index`` through its handle (thesis 2.1.4.2).

    Latch to the handle, retract the plungers, carry the handle along the circle about the
    table axis (``status()["table"]``: ``index_angles``, ``centre``, ``axis``) with a
    minimum-jerk angle profile, engage the plungers at the index, unlatch, withdraw. The table
    turns by the signed difference of the angles, without wrapping (the wrist turns with the
    handle, so the direct way is the one the arm can follow). ``coupling`` (7,) replaces the
    handle's component frame (world, at the table's current angle) and ``program`` names the
    program in the report, as in :func:`move_rail`.
    """
    run = ProgramRun(cell, program, report)
    st = cell.status().get("table", {})
    angles = [float(a) for a in st.get("index_angles", [])]
    if not 0 <= int(index) < len(angles) or int(index) != index:
        raise BadInput(f"{program}: index {index} does not exist; the table has indices "
                       f"0..{len(angles) - 1} at {angles} rad")
    centre = _vec(st.get("centre"), 3, [0.0, 0.0, 0.0])
    axis = _vec(st.get("axis"), 3, [0.0, 0.0, 1.0])
    axis = axis / np.linalg.norm(axis)
    check_arm_ready(cell, program)
    handle = find_component(cell, kind="table_handle")
    target = handle.coupling if coupling is None else np.asarray(coupling, dtype=np.float64)
    ts = cell.table.state()
    delta = angles[int(index)] - ts.angle
    with run.step("prepare tool changer"):
        free_tool_changer(cell, program)
    if ts.index == index and ts.plungers_engaged:
        run.check("table angle error", abs(delta), tolerance, "rad", device="table")
        return run.done()
    with run.step("approach handle"):
        approach(cell, target, approach_distance, "approach handle")
    with run.step("latch"):
        latch(cell, handle.name)
    with run.step("retract plungers"):
        cell.table.retract_plungers()
    with run.step("turn"):
        carry_handle(cell, centre, axis, delta, speed, "turn table")
    with run.step("engage plungers"):
        cell.table.engage_plungers()
        final = cell.table.state()
        run.check("table angle error", abs(final.angle - angles[int(index)]), tolerance, "rad",
                  device="table")
    with run.step("unlatch"):
        cell.tool_changer.unlock()
    with run.step("withdraw"):
        withdraw(cell, approach_distance)
    return run.done()


HexapodPlan = Mapping[str, tuple[ArrayLike, ArrayLike]]


def _margin_recorder(hexapod: Hexapod, margins: list[float]) -> Callable[[], None]:
    def record() -> None:
        margins.append(hexapod.state().min_margin)
    return record


def _checked_plan(cell: Cell, plan: HexapodPlan, start_tolerance: tuple[float, float]
                  ) -> dict[str, tuple[FloatArray, FloatArray]]:
    out: dict[str, tuple[FloatArray, FloatArray]] = {}
    for name, (t_in, p_in) in plan.items():
        if name not in cell.hexapods:
            raise NotFound(f"reconfigure_hexapods: no hexapod {name!r}; the cell has "
                           f"{sorted(cell.hexapods)}")
        t = np.asarray(t_in, dtype=np.float64)
        p = np.asarray(p_in, dtype=np.float64)
        if (t.ndim != 1 or t.size < 2 or p.shape != (t.size, 7) or not np.all(np.isfinite(t))
                or not np.all(np.isfinite(p)) or np.any(np.diff(t) <= 0.0)):
            raise BadInput(f"reconfigure_hexapods: the plan for {name} needs times (K,) strictly "
                           f"increasing and poses (K, 7) with K >= 2, got {t.shape} and "
                           f"{p.shape}")
        norms = np.linalg.norm(p[:, 3:], axis=1)
        if np.any(np.abs(norms - 1.0) > 1e-3):
            raise BadInput(f"reconfigure_hexapods: the plan for {name} has non-unit quaternions")
        p = np.concatenate([p[:, :3], p[:, 3:] / norms[:, None]], axis=1)
        top = cell.hexapods[name].state().top_pose
        d, a = pose_distance(p[0], top)
        if d > start_tolerance[0] or a > start_tolerance[1]:
            raise BadInput(f"reconfigure_hexapods: the plan for {name} starts {d * 1e3:.1f} mm / "
                           f"{np.degrees(a):.2f} deg from its top plate; let the cell plan from "
                           f"where the plates are (`cell sim hexapods --to WORKPIECE`, or a "
                           f"reconfigure_hexapods state with `to`), or run `cell recover`")
        out[name] = (t - t[0], p)
    return out


def reconfigure_hexapods(cell: Cell, plan: HexapodPlan, *, position_tolerance: float = 2e-3,
                         angle_tolerance: float = 0.01, approach_distance: float = APPROACH,
                         start_tolerance: tuple[float, float] = (2e-3, 0.02),
                         report: ProgramReport | None = None,
                         couplings: Mapping[str, ArrayLike] | None = None,
                         program: str = "reconfigure_hexapods") -> ProgramReport:
    """Carry every hexapod's top plate along its planned trajectory (thesis 2.1.4.3, Fig. 2.10).

    Parameters
    ----------
    plan : mapping
        Hexapod name -> ``(t, poses)``: times (K,) [s] and top-plate poses (K, 7) in the world
        frame, e.g. the via-T0 paths (3.23) of the layout module. The first pose must be the
        current top plate (within ``start_tolerance``); hexapods are reconfigured in order.
    position_tolerance, angle_tolerance : float
        Accepted final top-plate error [m], [rad].
    couplings : mapping of str to array-like (7,), optional
        Where the flange latches onto a hexapod (world frame), replacing its component frame
        (a taught program's holding pose carried to where the plate is now).
    program : str
        The program's name in the report and in its errors.

    For each hexapod: approach its coupling, latch, release the brakes, carry (the flange
    follows ``poses * top2flange``, with ``top2flange`` measured after latching; the smallest
    leg margin along the way is recorded), engage the brakes, unlatch, withdraw.
    """
    run = ProgramRun(cell, program, report)
    checked = _checked_plan(cell, plan, start_tolerance)
    check_arm_ready(cell, program)
    with run.step("prepare tool changer"):
        free_tool_changer(cell, program)
    for name, (t, poses) in checked.items():
        hexapod = cell.hexapods[name]
        coupling = (find_component(cell, kind="hexapod", name=name).coupling
                    if couplings is None or name not in couplings
                    else np.asarray(couplings[name], dtype=np.float64))
        with run.step(f"{name}: approach"):
            approach(cell, coupling, approach_distance, f"approach {name}")
        with run.step(f"{name}: latch"):
            latch(cell, name)
        with run.step(f"{name}: release brakes"):
            hexapod.release_brakes()
        with run.step(f"{name}: carry top plate"):
            flange = cell.arm.state().tool_pose
            top2flange = compose_poses(invert_pose(hexapod.state().top_pose), flange)
            path = compose_poses(poses, top2flange)
            path[0] = flange
            margins: list[float] = []
            follow_poses(cell, t, path, f"carry {name}",
                         monitor=_margin_recorder(hexapod, margins))
            run.check(f"{name}: min leg margin", min(margins), 0.0, "m", at_least=True,
                      device=name)
        with run.step(f"{name}: engage brakes"):
            hexapod.engage_brakes()
            d, a = pose_distance(hexapod.state().top_pose, poses[-1])
            run.check(f"{name}: top position error", d, position_tolerance, "m", device=name)
            run.check(f"{name}: top angle error", a, angle_tolerance, "rad", device=name)
        with run.step(f"{name}: unlatch"):
            cell.tool_changer.unlock()
        with run.step(f"{name}: withdraw"):
            withdraw(cell, approach_distance)
    return run.done()
