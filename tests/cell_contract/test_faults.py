"""Injected faults (the :class:`~engine.capabilities.FaultInjector` capability, which every
implementation under test has, over the wire too) surface as DeviceFault and leave the cell
safe."""

from __future__ import annotations

import pytest

from engine.errors import BadInput, DeviceError, DeviceFault, InterlockError
from engine.ports import Cell, MotionStatus, ScrewProgram, wait
from engine.programs import move_rail, pick_tool

from .helpers import assert_safe, faults, hold_pose_path, latch_onto, run, unlatch_and_withdraw


def test_lock_fails(cell: Cell) -> None:
    faults(cell).inject_fault("lock_fails")
    with pytest.raises(DeviceFault):
        latch_onto(cell, "rail_anchor")
    s = cell.tool_changer.state()
    assert not s.locked and s.attached == ""
    assert_safe(cell)
    cell.tool_changer.lock()                        # the next lock works
    assert cell.tool_changer.state().attached == "rail_anchor"
    unlatch_and_withdraw(cell)


def test_brake_fails_keeps_the_part_latched(cell: Cell) -> None:
    latch_onto(cell, "rail_anchor")
    cell.rail.release_brakes()
    faults(cell).inject_fault("brake_fails", "rail")
    with pytest.raises(DeviceFault):
        cell.rail.engage_brakes()
    assert not cell.rail.state().brakes_engaged
    with pytest.raises(InterlockError):             # the arm keeps holding the free part
        cell.tool_changer.unlock()
    cell.safe_stop()
    cell.rail.engage_brakes()                       # a retry works
    assert_safe(cell)
    unlatch_and_withdraw(cell)


def test_brake_fault_in_a_program_names_the_step(cell: Cell) -> None:
    lo, hi = cell.status()["rail"]["range"]
    target = min(hi, cell.rail.state().position + 0.1)
    faults(cell).inject_fault("brake_fails", "rail")
    with pytest.raises(DeviceFault, match="move_rail.*engage brakes"):
        move_rail(cell, target)
    assert cell.tool_changer.state().attached       # still latched: nothing is free
    assert not cell.arm.state().moving


def test_gripper_slips(cell: Cell) -> None:
    pick_tool(cell, "gripper")
    faults(cell).inject_fault("gripper_slips", "gripper")
    motion = cell.gripper.close()
    assert wait(motion, cell.clock, 5.0) is MotionStatus.FAILED
    assert isinstance(motion.error, DeviceFault)
    assert cell.gripper.state().holding == ""
    assert_safe(cell)


def test_screw_short(cell: Cell) -> None:
    pick_tool(cell, "screwdriver")
    faults(cell).inject_fault("screw_short", "screwdriver")
    motion = cell.screwdriver.run(ScrewProgram("torque", target=2.0, limit=40.0))
    assert wait(motion, cell.clock, 10.0) is MotionStatus.FAILED
    assert isinstance(motion.error, DeviceFault)
    result = cell.screwdriver.state().last_result
    assert result is not None and not result.ok and result.torque < 2.0
    ok = cell.screwdriver.run(ScrewProgram("torque", target=2.0, limit=40.0))
    assert wait(ok, cell.clock, 10.0) is MotionStatus.SUCCEEDED
    final = cell.screwdriver.state().last_result
    assert final is not None and final.ok


def test_collision_stops_the_arm(cell: Cell) -> None:
    faults(cell).inject_fault("collision", "arm")
    p0 = cell.arm.state().tool_pose
    goal = p0.copy()
    goal[2] += 0.05
    motion = run(cell, *hold_pose_path(p0, goal, 1.0))
    assert motion.status is MotionStatus.FAILED
    assert isinstance(motion.error, DeviceError)
    assert cell.arm.state().protective_stop
    assert_safe(cell)
    cell.arm.reset_protective_stop()
    again = run(cell, *hold_pose_path(cell.arm.state().tool_pose, goal, 1.0))
    assert again.status is MotionStatus.SUCCEEDED


def test_unknown_fault_is_refused(cell: Cell) -> None:
    with pytest.raises((BadInput, DeviceError, ValueError)):
        faults(cell).inject_fault("meteor", "arm")  # type: ignore[arg-type]
