"""Unit tests of the scripted fake cell and the clocks (engine.fake, engine.clock)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from engine.capabilities import FaultInjector
from engine.clock import ManualClock, WallClock
from engine.errors import BadInput, DeviceError, DeviceFault, InterlockError, NotFound
from engine.fake import (
    FakeCell,
    FakeCellConfig,
    FakeHexapodConfig,
    default_fake_cell,
    default_fake_cell_config,
)
from engine.fake.kinematics import (
    Q_HOME,
    flange_in_base_from_q,
    limit_violation,
    null_space_offset,
    q_from_flange_in_base,
)
from engine.fake.poses import compose, invert, pose_error, quaternion_from_rotvec
from engine.ports import MotionStatus, ScrewProgram, wait
from engine.programs import approach, latch, pick_tool, withdraw
from skills import DMP, CartesianDMP
from skills.ptp import minimum_jerk_pose


@pytest.fixture
def cell() -> FakeCell:
    return default_fake_cell()


def _line(cell: FakeCell, dp: list[float], duration: float = 1.0) -> tuple[np.ndarray,
                                                                           np.ndarray]:
    p0 = cell.arm.state().tool_pose
    goal = p0.copy()
    goal[:3] += dp
    t = np.linspace(0.0, duration, 51)
    return t, minimum_jerk_pose(p0, goal, duration, t).pose


# --- clocks ---------------------------------------------------------------------------------

def test_manual_clock_moves_only_when_slept_on() -> None:
    clock = ManualClock(5.0)
    assert clock.now() == 5.0
    clock.sleep(0.25)
    clock.advance(0.75)
    assert clock.now() == pytest.approx(6.0)
    with pytest.raises(BadInput, match=">= 0"):
        clock.sleep(-1.0)
    with pytest.raises(BadInput):
        clock.sleep(float("nan"))


def test_wall_clock_runs_by_itself() -> None:
    clock = WallClock()
    t0 = clock.now()
    clock.sleep(0.01)
    assert clock.now() - t0 >= 0.009


def test_fake_cell_advances_lazily_on_a_wall_clock() -> None:
    cell = default_fake_cell(WallClock())
    q0 = cell.arm.state().q
    q1 = q0 + np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.02])
    motion = cell.arm.follow_joint_trajectory([0.0, 0.05], [q0, q1])
    assert wait(motion, cell.clock, 2.0, tick=0.005) is MotionStatus.SUCCEEDED
    assert np.allclose(cell.arm.state().q, q1)


# --- kinematic stand-in ---------------------------------------------------------------------

def test_kinematics_round_trip_is_exact() -> None:
    rng = np.random.default_rng(0)
    for _ in range(50):
        w = rng.normal(size=3)
        w *= rng.uniform(0.0, 2.5) / np.linalg.norm(w)
        pose = np.concatenate([rng.uniform(-0.5, 0.5, 3),
                               quaternion_from_rotvec(w)])
        pose = compose(pose, np.array([0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0]))
        back = flange_in_base_from_q(q_from_flange_in_base(pose))
        d, a = pose_error(back, pose)
        assert d < 1e-12 and a < 1e-6


def test_null_space_offset_keeps_the_flange() -> None:
    q = Q_HOME + np.array([0.1, -0.2, 0.05, 0.3, 0.0, 0.1, -0.2])
    moved = q_from_flange_in_base(flange_in_base_from_q(q)) + null_space_offset(q)
    assert np.allclose(moved, q)
    assert limit_violation(Q_HOME) == ""
    assert "panda_joint4" in limit_violation(Q_HOME + np.array([0, 0, 0, 3.0, 0, 0, 0]))


def test_pose_helpers_invert() -> None:
    a = np.array([0.1, 0.2, 0.3, *quaternion_from_rotvec(np.array([0.3, -0.2, 0.5]))])
    ident = compose(a, invert(a))
    assert np.allclose(ident, [0, 0, 0, 1, 0, 0, 0])


# --- arm ------------------------------------------------------------------------------------

def test_joint_motion_interpolates_as_time_passes(cell: FakeCell) -> None:
    q0 = cell.arm.state().q
    q1 = q0 + 0.2
    q1[3] = q0[3] - 0.2
    motion = cell.arm.follow_joint_trajectory([0.0, 2.0], [q0, q1])
    cell.clock.sleep(1.0)
    assert motion.status is MotionStatus.RUNNING
    assert motion.progress == pytest.approx(0.5)
    s = cell.arm.state()
    assert s.moving and np.allclose(s.q, 0.5 * (q0 + q1))
    assert np.allclose(s.qd, (q1 - q0) / 2.0)
    cell.clock.sleep(1.5)
    assert motion.status is MotionStatus.SUCCEEDED and motion.progress == 1.0
    assert np.allclose(cell.arm.state().q, q1) and not cell.arm.state().moving


def test_cancel_and_stop_hold_position(cell: FakeCell) -> None:
    t, poses = _line(cell, [0.0, 0.0, 0.1], 2.0)
    motion = cell.arm.follow_cartesian_trajectory(t, poses)
    cell.clock.sleep(1.0)
    motion.cancel()
    assert motion.status is MotionStatus.STOPPED
    held = cell.arm.state().tool_pose
    cell.clock.sleep(1.0)
    assert np.allclose(cell.arm.state().tool_pose, held)
    assert 0.0 < held[2] - poses[0][2] < 0.1
    t, poses = _line(cell, [0.0, 0.0, 0.05])
    motion = cell.arm.follow_cartesian_trajectory(t, poses)
    cell.arm.stop()
    assert motion.status is MotionStatus.STOPPED


def test_a_second_motion_gravity_compensation_and_limits_are_refused(cell: FakeCell) -> None:
    t, poses = _line(cell, [0.0, 0.0, 0.05])
    cell.arm.follow_cartesian_trajectory(t, poses)
    with pytest.raises(InterlockError, match="running"):
        cell.arm.follow_cartesian_trajectory(t, poses)
    with pytest.raises(InterlockError, match="moves"):
        cell.arm.set_gravity_compensation(True)
    cell.clock.sleep(2.0)
    cell.arm.set_gravity_compensation(True)
    with pytest.raises(InterlockError, match="gravity compensation"):
        cell.arm.follow_cartesian_trajectory(*_line(cell, [0.0, 0.0, 0.01]))
    with pytest.raises(DeviceError, match="smaller steps"):
        cell.arm.guide_cartesian([0.2, 0, 0, 0, 0, 0])
    cell.arm.set_gravity_compensation(False)
    q0 = cell.arm.state().q
    far = q0 + np.array([0, 0, 0, 3.0, 0, 0, 0])
    with pytest.raises(DeviceError, match="joint limits"):
        cell.arm.follow_joint_trajectory([0.0, 10.0], [q0, far])
    with pytest.raises(DeviceError, match="shape"):
        cell.arm.follow_joint_trajectory([0.0, 1.0], [q0])
    with pytest.raises(DeviceError, match="increasing"):
        cell.arm.follow_joint_trajectory([1.0, 0.5], [q0, q0])


def test_guiding_past_a_joint_limit_is_refused_before_moving(cell: FakeCell) -> None:
    """A limit, not an interlock: a DeviceError as in the simulated cell, nothing moved."""
    cell.arm.set_gravity_compensation(True)
    for _ in range(100):
        q = cell.arm.state().q
        try:
            cell.arm.guide_joint([0.0, 0.0, 0.0, 0.2, 0.0, 0.0, 0.0])
        except DeviceError as err:
            assert not isinstance(err, InterlockError)
            assert "joint limits" in str(err)
            break
    else:
        raise AssertionError("guiding never reached the joint limit")
    assert np.allclose(cell.arm.state().q, q)


def test_play_joint_and_cartesian_dmps(cell: FakeCell) -> None:
    q0 = cell.arm.state().q
    t = np.linspace(0.0, 1.0, 101)
    goal = q0 + np.array([0.1, -0.1, 0.05, 0.0, 0.1, 0.0, 0.0])
    s = 10 * t**3 - 15 * t**4 + 6 * t**5
    dmp = DMP.fit(t, q0 + s[:, None] * (goal - q0), n_weights=10)
    motion = cell.arm.play(dmp, dt=0.01)
    assert wait(motion, cell.clock, 5.0) is MotionStatus.SUCCEEDED
    assert np.allclose(cell.arm.state().q, goal, atol=1e-2)
    p0 = cell.arm.state().tool_pose
    p1 = p0.copy()
    p1[2] += 0.05
    cdmp = CartesianDMP.fit(t, minimum_jerk_pose(p0, p1, 1.0, t).pose, n_weights=10)
    motion = cell.arm.play(cdmp, dt=0.01)
    assert wait(motion, cell.clock, 5.0) is MotionStatus.SUCCEEDED
    assert pose_error(cell.arm.state().tool_pose, p1)[0] < 2e-3
    with pytest.raises(DeviceError, match="7 dimensions"):
        cell.arm.play(DMP.fit(t, s[:, None] * np.ones((1, 2)), n_weights=5))


# --- passive parts --------------------------------------------------------------------------

def _latch(cell: FakeCell, name: str) -> None:
    comp = next(c for c in cell.components() if c.name == name)
    approach(cell, comp.coupling, 0.08, f"approach {name}")
    latch(cell, name)


def test_pushing_on_the_anchor_slides_the_base(cell: FakeCell) -> None:
    _latch(cell, "rail_anchor")
    cell.rail.release_brakes()
    x0 = cell.rail.state().position
    anchor = cell.arm.state().tool_pose
    t, poses = _line(cell, [-0.1, 0.0, 0.0], 2.0)
    assert wait(cell.arm.follow_cartesian_trajectory(t, poses), cell.clock, 5.0) \
        is MotionStatus.SUCCEEDED
    assert cell.rail.state().position == pytest.approx(x0 + 0.1)
    assert np.allclose(cell.arm.state().tool_pose, anchor)      # the flange stayed put


def test_guiding_the_rail_follows_its_axis_whichever_way_it_runs() -> None:
    """Hand guiding (engine.fake.guiding): the carriage moves by the nudge's component along
    the configured rail axis, across it nothing moves, and the flange stays on the anchor; no
    cell time passes."""
    import dataclasses

    axis = np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0)
    cell = FakeCell(dataclasses.replace(default_fake_cell_config(), rail_axis=tuple(axis)))
    _latch(cell, "rail_anchor")
    cell.rail.release_brakes()
    cell.arm.set_gravity_compensation(True)
    x0, t0 = cell.rail.state().position, cell.clock.now()
    anchor = cell.arm.state().tool_pose
    cell.arm.guide_cartesian([0.02, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert cell.rail.state().position == pytest.approx(x0 + 0.02 / np.sqrt(2.0))
    cell.arm.guide_cartesian([0.01, -0.01, 0.03, 0.0, 0.0, 0.1])       # across: ignored
    assert cell.rail.state().position == pytest.approx(x0 + 0.02 / np.sqrt(2.0))
    assert np.allclose(cell.arm.state().tool_pose, anchor)
    assert cell.clock.now() == t0
    with pytest.raises(DeviceError, match="smaller steps"):
        cell.arm.guide_cartesian([0.2, 0.2, 0.0, 0.0, 0.0, 0.0])


def test_pushing_across_the_rail_is_a_protective_stop(cell: FakeCell) -> None:
    _latch(cell, "rail_anchor")
    cell.rail.release_brakes()
    motion = cell.arm.follow_cartesian_trajectory(*_line(cell, [-0.05, 0.02, 0.0]))
    assert wait(motion, cell.clock, 5.0) is MotionStatus.FAILED
    assert "torque limit" in str(motion.error)
    assert cell.rail.state().brakes_engaged               # made safe
    cell.arm.reset_protective_stop()
    cell.rail.release_brakes()
    lo, hi = cell.status()["rail"]["range"]
    far = hi - cell.rail.state().position + 0.05
    motion = cell.arm.follow_cartesian_trajectory(*_line(cell, [-far, 0.0, 0.0], 3.0))
    assert wait(motion, cell.clock, 8.0) is MotionStatus.FAILED
    assert "end stop" in str(motion.error)
    assert cell.rail.state().position <= hi


def test_table_angle_follows_the_handle_and_leaving_the_circle_stops(cell: FakeCell) -> None:
    _latch(cell, "table_handle")
    cell.table.retract_plungers()
    assert cell.table.state().index is not None
    motion = cell.arm.follow_cartesian_trajectory(*_line(cell, [0.0, 0.0, 0.02]))
    assert wait(motion, cell.clock, 5.0) is MotionStatus.FAILED
    assert "circle" in str(motion.error)
    assert cell.table.state().plungers_engaged           # at an index: safe state engages


def test_hexapod_top_plate_follows_the_flange(cell: FakeCell) -> None:
    _latch(cell, "H1")
    h = cell.hexapods["H1"]
    top0 = h.state().top_pose
    with pytest.raises(InterlockError, match="drag"):
        cell.arm.follow_cartesian_trajectory(*_line(cell, [0.0, 0.0, 0.01]))
    h.release_brakes()
    assert wait(cell.arm.follow_cartesian_trajectory(*_line(cell, [0.0, 0.0, 0.01])),
                cell.clock, 5.0) is MotionStatus.SUCCEEDED
    assert h.state().top_pose[2] == pytest.approx(top0[2] + 0.01)
    assert 0.0 < h.state().min_margin < 0.04
    assert np.all(h.state().leg_lengths > 0.2)


def test_lock_with_nothing_aligned_closes_an_empty_latch(cell: FakeCell) -> None:
    cell.tool_changer.lock()
    s = cell.tool_changer.state()
    assert s.locked and s.attached == ""
    cell.tool_changer.unlock()
    assert not cell.tool_changer.state().locked


def test_lock_snaps_the_flange_onto_the_coupling(cell: FakeCell) -> None:
    comp = next(c for c in cell.components() if c.name == "trolley")
    near = comp.coupling.copy()
    near[:3] += [0.003, -0.002, 0.001]
    approach(cell, near, 0.08, "approach")
    cell.tool_changer.lock()
    assert cell.tool_changer.state().attached == "trolley"
    assert pose_error(cell.arm.state().tool_pose, comp.coupling)[0] < 1e-9
    with pytest.raises(InterlockError, match="drag"):        # fixed parts cannot be moved
        cell.arm.follow_cartesian_trajectory(*_line(cell, [0.0, 0.0, 0.01]))
    cell.tool_changer.unlock()


# --- tools ----------------------------------------------------------------------------------

def test_gripper_grasps_carries_and_releases_a_part(cell: FakeCell) -> None:
    with pytest.raises(InterlockError, match="pick it from its rack slot first"):
        cell.gripper.close()
    pick_tool(cell, "gripper")
    part = np.array(cell.status()["parts"]["X07"])
    grasp = np.concatenate([part[:3], cell.arm.state().tool_pose[3:]])
    approach(cell, grasp, 0.08, "approach X07")
    motion = cell.gripper.close()
    cell.clock.sleep(0.05)
    assert 0.04 < cell.gripper.state().width < 0.08
    assert wait(motion, cell.clock, 2.0) is MotionStatus.SUCCEEDED
    g = cell.gripper.state()
    assert g.holding == "X07" and g.width == pytest.approx(0.04)
    withdraw(cell, 0.05)
    assert cell.status()["parts"]["X07"][2] == pytest.approx(part[2] + 0.05)
    assert wait(cell.gripper.open(), cell.clock, 2.0) is MotionStatus.SUCCEEDED
    assert cell.gripper.state().holding == ""
    with pytest.raises(DeviceError, match="width"):
        cell.gripper.open(0.5)


def test_fingertips_are_exchanged_only_at_the_station(cell: FakeCell) -> None:
    pick_tool(cell, "gripper")
    with pytest.raises(InterlockError, match="station"):
        cell.gripper.exchange_fingertips("x07")
    station = next(c for c in cell.components() if c.kind == "fingertip_station")
    approach(cell, station.coupling, 0.08, "approach station")
    with pytest.raises(DeviceError, match="Unknown fingertip"):
        cell.gripper.exchange_fingertips("spoons")
    assert wait(cell.gripper.exchange_fingertips("x07"), cell.clock, 5.0) \
        is MotionStatus.SUCCEEDED
    assert cell.gripper.state().fingertips == "x07"


def test_screwdriver_programs(cell: FakeCell) -> None:
    pick_tool(cell, "screwdriver")
    motion = cell.screwdriver.run(ScrewProgram("angle", target=2.0, limit=5.0, speed=10.0))
    cell.clock.sleep(0.1)
    assert cell.screwdriver.state().running
    assert wait(motion, cell.clock, 2.0) is MotionStatus.SUCCEEDED
    result = cell.screwdriver.state().last_result
    assert result is not None and result.angle == pytest.approx(2.0)
    weak = cell.screwdriver.run(ScrewProgram("torque", target=50.0, limit=20.0))
    assert wait(weak, cell.clock, 5.0) is MotionStatus.FAILED
    result = cell.screwdriver.state().last_result
    assert result is not None and "not reached" in result.reason
    with pytest.raises(DeviceError, match="positive"):
        cell.screwdriver.run(ScrewProgram("torque", target=-1.0, limit=20.0))


# --- faults, events, status, inputs, frames -------------------------------------------------

def test_faults_match_device_and_count(cell: FakeCell) -> None:
    assert isinstance(cell, FaultInjector)          # a capability, not part of the Cell port
    _latch(cell, "H1")
    cell.hexapods["H1"].release_brakes()
    cell.inject_fault("brake_fails", "H2")                    # another device: no effect
    cell.hexapods["H1"].engage_brakes()
    cell.hexapods["H1"].release_brakes()
    cell.inject_fault("brake_fails", "H1", count=2)
    for _ in range(2):
        with pytest.raises(DeviceFault, match="did not engage"):
            cell.hexapods["H1"].engage_brakes()
    assert cell.status()["stuck"] == ["H1"]
    cell.safe_stop()                                          # cannot engage a stuck brake
    assert not cell.hexapods["H1"].state().brakes_engaged
    cell.hexapods["H1"].engage_brakes()
    assert cell.status()["stuck"] == []
    assert [f["device"] for f in cell.status()["faults_armed"]] == ["H2"]
    with pytest.raises(BadInput, match="Unknown fault"):
        cell.inject_fault("meteor")  # type: ignore[arg-type]
    with pytest.raises(BadInput, match="count"):
        cell.inject_fault("collision", count=0)


def test_collision_happens_half_way(cell: FakeCell) -> None:
    cell.inject_fault("collision")
    motion = cell.arm.follow_cartesian_trajectory(*_line(cell, [0.0, 0.0, 0.1], 2.0))
    assert wait(motion, cell.clock, 5.0) is MotionStatus.FAILED
    assert motion.progress == pytest.approx(0.5, abs=0.02)
    assert isinstance(motion.error, DeviceFault)
    assert cell.arm.state().protective_stop == "collision"
    kinds = [e.kind for e in cell.drain_events()]
    assert "fault" in kinds and "protective_stop" in kinds


def test_refusals_are_events(cell: FakeCell) -> None:
    cell.drain_events()
    with pytest.raises(InterlockError):
        cell.rail.release_brakes()
    (event,) = cell.drain_events()
    assert event.kind == "interlock" and event.level == "warning" and event.device == "rail"
    assert "rail_anchor" in event.message


def test_status_is_json_and_runs_are_deterministic() -> None:
    def run() -> str:
        cell = default_fake_cell()
        pick_tool(cell, "gripper")
        return json.dumps(cell.status(), sort_keys=True)

    assert run() == run()


def test_wrist_inputs_queue_events(cell: FakeCell) -> None:
    cell.clock.sleep(1.0)
    cell.press("switch1", True, user="op")
    cell.press("button_b")
    events = cell.wrist.poll()
    assert [(e.input, e.value, e.time) for e in events] == [("switch1", True, 1.0),
                                                             ("button_b", True, 1.0)]
    assert events[0].user == "op" and events[0].source == "script"
    assert cell.wrist.poll() == []
    cell.wrist.set_led("button_a", True)
    assert cell.wrist.leds()["button_a"] and not cell.wrist.leds()["switch1"]
    with pytest.raises(BadInput):
        cell.press("knob")  # type: ignore[arg-type]


def test_frames(cell: FakeCell) -> None:
    assert "rail_anchor" in cell.frames.names()
    with pytest.raises(NotFound, match="known frames"):
        cell.frames.get("nowhere")
    cell.frames.set("new", [0, 0, 0, 2.0 / 2.0002, 0, 0, 0])
    assert np.linalg.norm(cell.frames.get("new")[3:]) == pytest.approx(1.0)
    with pytest.raises(BadInput, match="unit quaternion"):
        cell.frames.set("new", [0, 0, 0, 2, 0, 0, 0])
    with pytest.raises(BadInput, match="7 finite"):
        cell.frames.set("new", [0, 0, 0])


def test_a_custom_config() -> None:
    base = default_fake_cell_config()
    config = FakeCellConfig(
        name="small", hexapods=(FakeHexapodConfig("Hx", (1.1, 0.0, 0.0, 1, 0, 0, 0),
                                                  (1.1, 0.0, 0.2, 1, 0, 0, 0),
                                                  leg_min=0.15, leg_max=0.3),),
        tools=base.tools)
    cell = FakeCell(config)
    assert list(cell.hexapods) == ["Hx"] and cell.name == "small"
    assert cell.status()["hexapods"]["Hx"]["leg_range"] == [0.15, 0.3]


def test_bad_configs_fail_at_construction() -> None:
    with pytest.raises(BadInput, match="rail_range"):
        FakeCellConfig(rail_range=(1.0, 0.0))
    base = default_fake_cell_config()
    with pytest.raises(BadInput, match="unique"):
        FakeCellConfig(tools=base.tools + base.tools)
    with pytest.raises(BadInput, match="fingertips"):
        FakeCellConfig(fingertips="none")
