"""Interlocks 1-7 of engine/ports.py: each refused with a clear error, nothing changed."""

from __future__ import annotations

import numpy as np
import pytest

from engine.errors import DeviceError, InterlockError, ProtectiveStop
from engine.ports import Cell, MotionStatus
from engine.programs import pick_tool
from engine.programs.passive import rotated_about

from .helpers import (
    assert_safe,
    first_hexapod,
    hold_pose_path,
    latch_onto,
    run,
    unlatch_and_withdraw,
)


def test_brakes_release_only_while_latched_onto_that_part(cell: Cell) -> None:
    with pytest.raises(InterlockError, match="latched"):
        cell.rail.release_brakes()
    with pytest.raises(InterlockError):
        cell.table.retract_plungers()
    for h in cell.hexapods.values():
        with pytest.raises(InterlockError):
            h.release_brakes()
    assert_safe(cell)
    latch_onto(cell, "rail_anchor")                 # latched, but onto another part
    with pytest.raises(InterlockError):
        cell.table.retract_plungers()
    with pytest.raises(InterlockError):
        cell.hexapods[first_hexapod(cell)].release_brakes()
    assert_safe(cell)


def test_rail_unlatch_only_with_brakes_engaged(cell: Cell) -> None:
    latch_onto(cell, "rail_anchor")
    cell.rail.release_brakes()
    assert not cell.rail.state().brakes_engaged
    with pytest.raises(InterlockError, match="brake"):
        cell.tool_changer.unlock()
    s = cell.tool_changer.state()
    assert s.locked and s.attached
    cell.rail.engage_brakes()
    unlatch_and_withdraw(cell)
    assert cell.tool_changer.state().attached == ""


def test_table_unlatch_only_with_plungers_engaged(cell: Cell) -> None:
    latch_onto(cell, "table_handle")
    cell.table.retract_plungers()
    with pytest.raises(InterlockError, match="plunger"):
        cell.tool_changer.unlock()
    assert cell.tool_changer.state().locked
    cell.table.engage_plungers()
    unlatch_and_withdraw(cell)


def test_hexapod_unlatch_only_with_brakes_engaged(cell: Cell) -> None:
    name = first_hexapod(cell)
    latch_onto(cell, "hexapod", name)
    cell.hexapods[name].release_brakes()
    with pytest.raises(InterlockError):
        cell.tool_changer.unlock()
    assert cell.tool_changer.state().attached == name
    cell.hexapods[name].engage_brakes()
    unlatch_and_withdraw(cell)


def test_plungers_engage_only_at_an_index(cell: Cell) -> None:
    latch_onto(cell, "table_handle")
    cell.table.retract_plungers()
    st = cell.status()["table"]
    centre = np.asarray(st["centre"], dtype=float)
    axis = np.asarray(st.get("axis", [0, 0, 1]), dtype=float)
    t = np.linspace(0.0, 1.0, 51)
    s = 10 * t**3 - 15 * t**4 + 6 * t**5
    poses = rotated_about(cell.arm.state().tool_pose, centre, axis, 0.2 * s)
    assert run(cell, t, poses).status is MotionStatus.SUCCEEDED
    assert cell.table.state().index is None
    with pytest.raises(InterlockError, match="index"):
        cell.table.engage_plungers()
    assert not cell.table.state().plungers_engaged
    assert run(cell, t, rotated_about(cell.arm.state().tool_pose, centre, axis,
                                       -0.2 * s)).status is MotionStatus.SUCCEEDED
    cell.table.engage_plungers()
    assert cell.table.state().plungers_engaged


def test_tool_unlocked_only_when_docked(cell: Cell) -> None:
    pick_tool(cell, "gripper")
    with pytest.raises(InterlockError, match="dock"):
        cell.tool_changer.unlock()
    assert cell.tool_changer.state().attached == "gripper"


def test_tool_changer_changes_state_only_with_air(cell: Cell) -> None:
    cell.tool_changer.set_air(False)
    with pytest.raises(InterlockError, match="air"):
        cell.tool_changer.lock()
    assert not cell.tool_changer.state().locked
    latch_onto(cell, "rail_anchor")
    cell.tool_changer.set_air(False)
    with pytest.raises(InterlockError, match="air"):
        cell.tool_changer.unlock()
    assert cell.tool_changer.state().locked
    cell.tool_changer.set_air(True)
    unlatch_and_withdraw(cell)


def test_guiding_only_in_gravity_compensation(cell: Cell) -> None:
    q0 = cell.arm.state().q
    with pytest.raises(InterlockError, match="gravity compensation"):
        cell.arm.guide_joint(np.full(7, 0.01))
    with pytest.raises(InterlockError, match="gravity compensation"):
        cell.arm.guide_cartesian([0.01, 0, 0, 0, 0, 0])
    assert np.allclose(cell.arm.state().q, q0)
    cell.arm.set_gravity_compensation(True)
    p0 = cell.arm.state().tool_pose
    cell.arm.guide_cartesian([0.01, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert np.linalg.norm(cell.arm.state().tool_pose[:3] - p0[:3] - [0.01, 0, 0]) < 2e-3
    q1 = cell.arm.state().q
    cell.arm.guide_joint([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.02])
    assert cell.arm.state().q[6] == pytest.approx(q1[6] + 0.02, abs=2e-3)
    cell.arm.set_gravity_compensation(False)


def test_no_motion_drags_a_braked_part(cell: Cell) -> None:
    latch_onto(cell, "rail_anchor")
    p0 = cell.arm.state().tool_pose
    goal = p0.copy()
    goal[0] -= 0.05
    t, poses = hold_pose_path(p0, goal, 1.0)
    with pytest.raises(InterlockError, match="drag|brak"):
        cell.arm.follow_cartesian_trajectory(t, poses)
    cell.arm.set_gravity_compensation(True)
    with pytest.raises(InterlockError):
        cell.arm.guide_cartesian([0.01, 0, 0, 0, 0, 0])
    cell.arm.set_gravity_compensation(False)
    assert np.allclose(cell.arm.state().tool_pose[:3], p0[:3], atol=1e-4)
    assert cell.rail.state().brakes_engaged
    unlatch_and_withdraw(cell)


def test_hexapod_leg_limit_is_a_protective_stop(cell: Cell) -> None:
    name = first_hexapod(cell)
    latch_onto(cell, "hexapod", name)
    cell.hexapods[name].release_brakes()
    p0 = cell.arm.state().tool_pose
    goal = p0.copy()
    goal[2] += 0.2
    motion = run(cell, *hold_pose_path(p0, goal, 3.0))
    assert motion.status is MotionStatus.FAILED
    assert isinstance(motion.error, ProtectiveStop)
    assert cell.arm.state().protective_stop
    assert cell.hexapods[name].state().min_margin > -5e-3      # stopped at the limit
    assert_safe(cell)
    with pytest.raises(DeviceError):                 # no motion until reset
        run(cell, *hold_pose_path(cell.arm.state().tool_pose, p0, 1.0))
    cell.arm.reset_protective_stop()
    assert cell.arm.state().protective_stop == ""
    unlatch_and_withdraw(cell)


def test_velocity_limit_refused_before_moving(cell: Cell) -> None:
    q0 = cell.arm.state().q
    q = np.stack([q0, q0 + np.array([0.5, 0, 0, 0, 0, 0, 0])])
    with pytest.raises(DeviceError):
        cell.arm.follow_joint_trajectory([0.0, 0.01], q)
    assert np.allclose(cell.arm.state().q, q0)
    assert not cell.arm.state().moving


def test_trajectory_must_start_at_the_current_state(cell: Cell) -> None:
    q0 = cell.arm.state().q
    q = np.stack([q0 + 0.1, q0 + 0.1])
    with pytest.raises(DeviceError):
        cell.arm.follow_joint_trajectory([0.0, 1.0], q)
    withdraw_goal = cell.arm.state().tool_pose.copy()
    withdraw_goal[2] += 0.1
    with pytest.raises(DeviceError):
        cell.arm.follow_cartesian_trajectory([0.0, 1.0], [withdraw_goal, withdraw_goal])
    assert not cell.arm.state().moving
