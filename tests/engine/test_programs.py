"""Unit tests of the reconfiguration programs on the fake cell (engine.programs)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from engine.errors import BadInput, DeviceFault, InterlockError, NotFound, ProtectiveStop
from engine.fake import FakeCell, default_fake_cell
from engine.ports import MotionStatus, wait
from engine.programs import (
    ProgramReport,
    calibrate_component,
    move_rail,
    pick_tool,
    place_tool,
    reconfigure_hexapods,
    slot_of,
    turn_table,
)
from engine.programs.moves import compose_poses, invert_pose, pose_distance
from engine.programs.passive import rotated_about
from skills.ptp import minimum_jerk_pose


@pytest.fixture
def cell() -> FakeCell:
    return default_fake_cell()


def _plan(cell: FakeCell, name: str, dp: list[float], duration: float = 2.0
          ) -> tuple[np.ndarray, np.ndarray]:
    top = cell.hexapods[name].state().top_pose
    goal = top.copy()
    goal[:3] += dp
    t = np.linspace(0.0, duration, 101)
    return t, minimum_jerk_pose(top, goal, duration, t).pose


def _assert_safe(cell: FakeCell) -> None:
    assert cell.rail.state().brakes_engaged and not cell.arm.state().moving
    assert all(h.state().brakes_engaged for h in cell.hexapods.values())


def test_move_rail_report_and_timing(cell: FakeCell) -> None:
    report = move_rail(cell, 0.5)
    assert report.ok and report.error == ""
    push = next(s for s in report.steps if s.name == "push base")
    assert 1.0 <= push.end - push.start <= 12.0          # thesis 2.1.4.1: 4-12 s in all
    assert all(s.end >= s.start for s in report.steps)
    d = json.loads(json.dumps(report.to_dict()))
    assert ProgramReport.from_dict(d).to_dict() == d
    assert any("rail position error" in line for line in report.lines())


def test_move_rail_when_already_there_does_not_move(cell: FakeCell) -> None:
    t0 = cell.clock.now()
    report = move_rail(cell, cell.rail.state().position)
    assert report.ok and cell.clock.now() == t0
    assert report.check("rail position error").value == 0.0


def test_bad_arguments_fail_before_anything_moves(cell: FakeCell) -> None:
    q0 = cell.arm.state().q
    with pytest.raises(BadInput, match="outside the rail range"):
        move_rail(cell, 5.0)
    with pytest.raises(BadInput, match="index 7"):
        turn_table(cell, 7)
    with pytest.raises(NotFound, match="no hexapod"):
        reconfigure_hexapods(cell, {"H9": _plan(cell, "H1", [0, 0, 0.01])})
    with pytest.raises(BadInput, match="starts"):
        reconfigure_hexapods(cell, {"H2": _plan(cell, "H1", [0, 0, 0.01])})
    with pytest.raises(BadInput, match="strictly"):
        reconfigure_hexapods(cell, {"H1": (np.zeros(3), np.zeros((3, 7)))})
    with pytest.raises(NotFound):
        pick_tool(cell, "hammer")
    with pytest.raises(BadInput, match="cannot latch"):
        calibrate_component(cell, "slot_gripper")
    assert np.allclose(cell.arm.state().q, q0) and cell.clock.now() == 0.0


def test_preconditions_refuse_early(cell: FakeCell) -> None:
    with pytest.raises(InterlockError, match="not mounted"):
        place_tool(cell, "gripper")
    pick_tool(cell, "screwdriver")
    t0 = cell.clock.now()
    for program in (lambda: turn_table(cell, 0), lambda: move_rail(cell, 0.4),
                    lambda: reconfigure_hexapods(cell, {"H1": _plan(cell, "H1", [0, 0, 0.01])}),
                    lambda: pick_tool(cell, "gripper")):
        with pytest.raises(InterlockError, match="holds 'screwdriver'"):
            program()
    assert cell.clock.now() == t0
    assert pick_tool(cell, "screwdriver").ok            # already mounted: nothing to do
    cell.arm.set_gravity_compensation(True)
    with pytest.raises(InterlockError, match="gravity compensation"):
        place_tool(cell, "screwdriver")


def test_a_failing_step_is_named_and_the_cell_made_safe(cell: FakeCell) -> None:
    cell.inject_fault("lock_fails")
    report = ProgramReport("")
    with pytest.raises(DeviceFault, match=r"move_rail: step 3 'latch'"):
        move_rail(cell, 0.5, report=report)
    assert not report.ok and "latch" in report.error
    assert [s.ok for s in report.steps] == [True, True, False]
    assert report.steps[-1].detail
    _assert_safe(cell)
    assert any(e.kind == "safe_stop" for e in cell.drain_events())


def test_hexapod_over_its_leg_limit_stops_in_the_carry(cell: FakeCell) -> None:
    with pytest.raises(ProtectiveStop, match="H1: carry top plate.*leg limit"):
        reconfigure_hexapods(cell, {"H1": _plan(cell, "H1", [0.0, 0.0, 0.1])})
    assert cell.hexapods["H1"].state().brakes_engaged
    assert cell.hexapods["H1"].state().min_margin >= 0.0
    assert cell.tool_changer.state().attached == "H1"      # still holding the plate
    with pytest.raises(InterlockError, match="protective stop"):
        move_rail(cell, 0.4)


def test_reconfigure_two_hexapods_in_order(cell: FakeCell) -> None:
    plan = {"H2": _plan(cell, "H2", [0.01, 0.0, -0.01]), "H1": _plan(cell, "H1", [0, 0.01, 0])}
    report = reconfigure_hexapods(cell, plan)
    names = [s.name for s in report.steps]
    assert names.index("H2: carry top plate") < names.index("H1: carry top plate")
    for name, (_, poses) in plan.items():
        assert pose_distance(cell.hexapods[name].state().top_pose, poses[-1])[0] < 1e-6
        assert 0.0 < report.check(f"{name}: min leg margin").value < 0.04


def test_turn_table_both_ways_and_to_the_current_index(cell: FakeCell) -> None:
    assert turn_table(cell, 2).ok and cell.table.state().index == 2
    assert turn_table(cell, 0).ok and cell.table.state().index == 0
    assert cell.table.state().angle == pytest.approx(-np.pi / 2, abs=1e-9)
    t0 = cell.clock.now()
    assert turn_table(cell, 0).ok and cell.clock.now() == t0


def test_rotated_about_is_a_rotation() -> None:
    pose = np.array([1.0, 0.0, 0.5, 1.0, 0.0, 0.0, 0.0])
    out = rotated_about(pose, np.zeros(3), np.array([0.0, 0.0, 1.0]), np.array([0.0, np.pi / 2]))
    assert np.allclose(out[0], pose)
    assert np.allclose(out[1, :3], [0.0, 1.0, 0.5])
    assert np.allclose(out[1, 3:], [np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)])


def test_pose_helpers_round_trip() -> None:
    rng = np.random.default_rng(1)
    q = rng.normal(size=4)
    a = np.concatenate([rng.normal(size=3), q / np.linalg.norm(q)])
    ident = compose_poses(a, invert_pose(a))
    assert np.allclose(ident[:3], 0.0) and abs(abs(ident[3]) - 1.0) < 1e-12


def test_pick_and_place_every_tool(cell: FakeCell) -> None:
    for tool in ("gripper", "screwdriver"):
        assert slot_of(cell, tool) == f"slot_{tool}"
        pick_tool(cell, tool)
        assert cell.tool_changer.state().attached == tool
        report = place_tool(cell, tool)
        assert report.check("docking offset").value < 1e-9
        assert cell.status()["tools"][tool]["docked"]


def test_calibration_needs_the_flange_on_the_coupling(cell: FakeCell) -> None:
    with pytest.raises(DeviceFault, match="not aligned"):
        calibrate_component(cell, "trolley")
    cell.safe_stop()
    cell.tool_changer.unlock()                        # the empty latch closed; open it
    coupling = next(c.coupling for c in cell.components() if c.name == "trolley")
    from engine.programs import approach

    near = coupling.copy()
    near[:3] += [0.002, 0.0, 0.0]
    approach(cell, near, 0.08, "guide")
    cell.frames.set("trolley", near)
    report = calibrate_component(cell, "trolley")
    assert pose_distance(cell.frames.get("trolley"), coupling)[0] < 1e-9
    assert report.check("latch pull").value == pytest.approx(0.002)
    assert report.check("frame change").value == pytest.approx(0.002)
    assert cell.tool_changer.state().attached == ""


def test_motion_timeout_is_a_device_error(cell: FakeCell) -> None:
    from engine.programs.moves import run_motion

    q0 = cell.arm.state().q
    motion = cell.arm.follow_joint_trajectory([0.0, 10.0], [q0, q0 + 0.01])
    with pytest.raises(Exception, match="did not finish"):
        run_motion(cell, motion, 1.0, "slow move")
    assert motion.status is MotionStatus.STOPPED
    assert wait(motion, cell.clock, 1.0) is MotionStatus.STOPPED
