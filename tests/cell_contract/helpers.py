"""Set-up steps and safety assertions of the contract suite (ports and programs only)."""

from __future__ import annotations

from typing import Any

import numpy as np

from engine.capabilities import FaultInjector
from engine.ports import Cell, Component, ComponentKind, wait
from engine.programs import approach, latch, withdraw
from engine.programs.moves import backed_off, pose_distance

APPROACH = 0.08


def component(cell: Cell, kind: ComponentKind, name: str = "") -> Component:
    found = [c for c in cell.components() if c.kind == kind and (not name or c.name == name)]
    assert found, f"the cell has no component of kind {kind!r} {name!r}"
    return found[0]


def faults(cell: Cell) -> FaultInjector:
    """The cell as a :class:`~engine.capabilities.FaultInjector` (every implementation under
    test takes faults; a real cell would not)."""
    assert isinstance(cell, FaultInjector), f"{cell!r} takes no injected faults"
    return cell


def latch_onto(cell: Cell, kind: ComponentKind, name: str = "") -> str:
    """Approach and latch onto a component of ``kind``; returns its name."""
    comp = component(cell, kind, name)
    cell.tool_changer.set_air(True)
    approach(cell, comp.coupling, APPROACH, f"approach {comp.name}")
    latch(cell, comp.name)
    return comp.name


def unlatch_and_withdraw(cell: Cell) -> None:
    cell.tool_changer.unlock()
    withdraw(cell, APPROACH)


def guide_to(cell: Cell, pose: np.ndarray, *, max_nudges: int = 200) -> None:
    """Hand-guide (gravity compensation on) the flange onto ``pose`` in small nudges."""
    from skills.rotations import (
        compact_axis_angle_from_quaternion,
        pick_closest_quaternion,
        quaternion_conjugate,
        quaternion_multiply,
    )

    cell.arm.set_gravity_compensation(True)
    for _ in range(max_nudges):
        now = cell.arm.state().tool_pose
        dp = pose[:3] - now[:3]
        dq = quaternion_multiply(pose[3:], quaternion_conjugate(now[3:]))
        rot = compact_axis_angle_from_quaternion(pick_closest_quaternion(dq, [1.0, 0, 0, 0]))
        d, a = float(np.linalg.norm(dp)), float(np.linalg.norm(rot))
        if d < 5e-4 and a < 5e-3:
            return
        cell.arm.guide_cartesian(np.concatenate([dp * min(1.0, 0.04 / max(d, 1e-12)),
                                                 rot * min(1.0, 0.15 / max(a, 1e-12))]))
    raise AssertionError(f"could not guide the flange onto {pose} in {max_nudges} nudges")


def first_hexapod(cell: Cell) -> str:
    return sorted(cell.hexapods)[0]


def hold_pose_path(start: np.ndarray, goal: np.ndarray, duration: float
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Straight-line minimum-jerk poses from ``start`` to ``goal`` (times, poses)."""
    from skills.ptp import minimum_jerk_pose

    t = np.linspace(0.0, duration, int(duration / 0.02) + 1)
    return t, minimum_jerk_pose(start, goal, duration, t).pose


def run(cell: Cell, t: np.ndarray, poses: np.ndarray) -> Any:
    """Follow a Cartesian path; returns the motion after it ended."""
    motion = cell.arm.follow_cartesian_trajectory(t, poses)
    wait(motion, cell.clock, float(t[-1]) * 2 + 2.0)
    return motion


def assert_safe(cell: Cell, *, except_stuck: tuple[str, ...] = ()) -> None:
    """Brakes engaged, plungers engaged (when at an index), the arm still."""
    assert not cell.arm.state().moving, "the arm still moves"
    if "rail" not in except_stuck:
        assert cell.rail.state().brakes_engaged, "rail brakes released"
    ts = cell.table.state()
    if ts.index is not None and "table" not in except_stuck:
        assert ts.plungers_engaged, "table plungers retracted at an index"
    for name, h in cell.hexapods.items():
        if name not in except_stuck:
            assert h.state().brakes_engaged, f"{name} brakes released"


def near(a: np.ndarray, b: np.ndarray, tol: float = 1e-3) -> bool:
    return pose_distance(a, b)[0] <= tol


__all__ = ["APPROACH", "assert_safe", "backed_off", "component", "faults", "first_hexapod",
           "hold_pose_path", "latch_onto", "near", "run", "unlatch_and_withdraw"]
