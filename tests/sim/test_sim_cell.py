"""The simulated cell: physics honesty, time stepping, interlocks the ports promise, faults,
persistence and pictures (behaviour shared with the fake lives in tests/cell_contract)."""

from __future__ import annotations

import json
import re
import time
from pathlib import Path

import numpy as np
import pytest

from engine.capabilities import FaultInjector
from engine.errors import BadInput, DeviceError, DeviceFault, InterlockError, NotFound
from engine.ports import MotionStatus, wait
from engine.programs import approach, latch, move_linear, withdraw
from sim.cell import make_sim_cell, parse_config
from sim.cell.devices.frames import SimFrames
from sim.cell.snapshot import png_bytes
from sim.robot.params import panda_params


def _component(cell, kind: str, name: str = ""):  # type: ignore[no-untyped-def]
    return next(c for c in cell.components() if c.kind == kind and (not name or c.name == name))


@pytest.fixture()
def cell():  # type: ignore[no-untyped-def]
    c = make_sim_cell(config=None, seed=0)
    yield c
    c.close()


def _latch(cell, kind: str, name: str = "") -> str:  # type: ignore[no-untyped-def]
    comp = _component(cell, kind, name)
    approach(cell, comp.coupling, 0.08, f"approach {comp.name}")
    latch(cell, comp.name)
    return str(comp.name)


def test_default_cell_has_every_part_and_a_json_status(cell) -> None:  # type: ignore[no-untyped-def]
    kinds = {c.kind for c in cell.components()}
    assert {"rail_anchor", "table_handle", "hexapod", "tool", "rack_slot", "fingertip_station",
            "trolley"} <= kinds
    st = json.loads(json.dumps(cell.status()))
    assert st["mode"] == "kinematic"
    assert sorted(st["hexapods"]) == ["H1", "H2", "H3"]
    assert all(h["min_margin"] > 0 for h in st["hexapods"].values())
    assert st["rail"]["position"] == pytest.approx(0.55)


def test_sleep_advances_exactly_and_free_space_is_kinematic(cell) -> None:  # type: ignore[no-untyped-def]
    t0 = cell.clock.now()
    cell.clock.sleep(0.37)
    assert cell.clock.now() == pytest.approx(t0 + 0.37)
    assert cell.physics_steps == 0               # nothing passive free: no physics step
    with pytest.raises(BadInput):
        cell.clock.sleep(-1.0)


def test_rail_push_moves_the_carriage_physically_and_records_torques(cell) -> None:  # type: ignore[no-untyped-def]
    """Latched to the anchor with the brakes released, commanding the flange by -d pushes the
    base by +d through the constraint (dynamic steps); torques stay within the datasheet."""
    _latch(cell, "rail_anchor")
    cell.rail.release_brakes()
    assert cell.status()["mode"] == "dynamic"
    cell.start_recording()
    start = cell.rail.state().position
    goal = cell.arm.state().tool_pose
    goal[0] -= 0.1
    move_linear(cell, goal, "push", speed=0.1)
    tel = cell.stop_recording()
    assert cell.rail.state().position == pytest.approx(start + 0.1, abs=1e-3)
    anchor = _component(cell, "rail_anchor").coupling
    assert np.linalg.norm(cell.arm.state().tool_pose[:3] - anchor[:3]) < 1e-3
    tau = np.abs(tel.tau)
    assert len(tel.t) and np.all(tau.max(axis=0) < panda_params().effort)
    assert tau.max() > 1.0                       # the arm really pushed
    assert cell.physics_steps > 0


def test_engaging_brakes_while_pushing_is_a_protective_stop(cell) -> None:  # type: ignore[no-untyped-def]
    _latch(cell, "rail_anchor")
    cell.rail.release_brakes()
    goal = cell.arm.state().tool_pose
    goal[0] -= 0.1
    t = np.linspace(0.0, 2.0, 101)
    u = (t / 2.0)[:, None]
    start = cell.arm.state().tool_pose
    poses = start + (u ** 3 * (10 - 15 * u + 6 * u * u)) * (goal - start)
    motion = cell.arm.follow_cartesian_trajectory(t, poses)
    cell.clock.sleep(0.5)
    cell.rail.engage_brakes()
    assert motion.status is MotionStatus.FAILED
    assert "drag" in str(motion.error)
    assert cell.arm.state().protective_stop
    assert cell.rail.state().brakes_engaged


def test_motion_latched_to_a_braked_part_is_refused_before_it_starts(cell) -> None:  # type: ignore[no-untyped-def]
    _latch(cell, "rail_anchor")
    pos = cell.rail.state().position
    with pytest.raises(InterlockError, match="drag"):
        withdraw(cell, 0.05)
    assert cell.rail.state().position == pos


def test_table_turns_only_with_plungers_retracted_and_engages_only_at_an_index(cell) -> None:  # type: ignore[no-untyped-def]
    _latch(cell, "table_handle")
    cell.table.retract_plungers()
    start = cell.arm.state().tool_pose
    path = cell.parts.table.handle_path(np.linspace(0.0, 0.3, 51))
    from sim.conventions import pose7_from_transform

    poses = np.array([pose7_from_transform(T) for T in path])
    poses[0] = start
    m = cell.arm.follow_cartesian_trajectory(np.linspace(0.0, 1.5, 51), poses)
    assert wait(m, cell.clock, 4.0) is MotionStatus.SUCCEEDED
    assert cell.table.state().angle == pytest.approx(0.3, abs=5e-3)
    with pytest.raises(InterlockError, match="between indices"):
        cell.table.engage_plungers()
    assert not cell.table.state().plungers_engaged


def test_hexapod_leg_limit_stops_within_a_step(cell) -> None:  # type: ignore[no-untyped-def]
    """Lifting a released top plate 0.2 m exceeds the legs: protective stop, never silent;
    the plate stops within a few mm of the limit and the brakes engage."""
    name = _latch(cell, "hexapod", "H2")
    cell.hexapods[name].release_brakes()
    goal = cell.arm.state().tool_pose
    goal[2] += 0.2
    with pytest.raises(DeviceError):
        move_linear(cell, goal, "lift", speed=0.1)
    st = cell.arm.state()
    assert "leg" in st.protective_stop or "angle" in st.protective_stop
    hs = cell.hexapods[name].state()
    assert hs.brakes_engaged
    assert -0.005 < hs.min_margin < 0.0
    assert cell.parts.hexapods[name].n_full_checks >= 2


def test_lock_fault_and_brake_fault(cell) -> None:  # type: ignore[no-untyped-def]
    comp = _component(cell, "rail_anchor")
    approach(cell, comp.coupling, 0.08, "approach")
    assert isinstance(cell, FaultInjector)          # a capability, not part of the Cell port
    cell.inject_fault("lock_fails")
    with pytest.raises(DeviceFault):
        cell.tool_changer.lock()
    assert not cell.tool_changer.state().locked
    cell.tool_changer.lock()
    cell.rail.release_brakes()
    cell.inject_fault("brake_fails", "rail")
    with pytest.raises(DeviceFault):
        cell.rail.engage_brakes()
    assert not cell.rail.state().brakes_engaged
    with pytest.raises(InterlockError):
        cell.tool_changer.unlock()
    cell.rail.engage_brakes()
    cell.tool_changer.unlock()


def test_the_per_step_answers_agree_with_the_interlocks(cell) -> None:  # type: ignore[no-untyped-def]
    """fixed and the latch's dynamic (read every physics step, no records built) give the
    answers of the Attachment the interlocks read, for every part, braked and released."""
    parts = cell.parts
    latch = parts.latch
    for released in (False, True):
        for part in parts.braked:
            part.engaged = not released
        for name, part in parts.items():
            held = part.attachment()
            assert held.name == name
            assert part.fixed == held.holds_still, name
            latch.part, latch.locked = part, True
            assert latch.dynamic == held.free_passive, name
            assert latch.attachment() == held
        latch.part, latch.locked = None, False
    for part in parts.braked:
        part.engaged = True
    assert not latch.dynamic and latch.attachment().kind == "nothing"


def test_a_guided_part_stays_where_the_nudge_left_it_while_time_passes(cell) -> None:  # type: ignore[no-untyped-def]
    """Guiding teleports the part and the arm; the cell then steps dynamics (latched onto a
    free part) and the motors hold the guided configuration instead of the old one."""
    _latch(cell, "rail_anchor")
    cell.rail.release_brakes()
    cell.arm.set_gravity_compensation(True)
    x0 = cell.rail.state().position
    cell.clock.sleep(0.1)                      # the stepper configured the motors at x0
    for _ in range(5):
        cell.arm.guide_cartesian([0.01, 0, 0, 0, 0, 0])
    q1 = cell.arm.state().q
    cell.clock.sleep(0.5)
    assert cell.status()["mode"] == "dynamic"
    assert cell.rail.state().position == pytest.approx(x0 + 0.05, abs=1e-3)
    assert np.allclose(cell.arm.state().q, q1, atol=2e-3)
    assert not cell.arm.state().protective_stop
    cell.arm.set_gravity_compensation(False)
    cell.rail.engage_brakes()


def test_path_ik_error_carries_its_knot_instead_of_a_parsed_message(cell) -> None:  # type: ignore[no-untyped-def]
    """Regression: ik_path read the knot index out of the message (int(str(exc).split()[1]))."""
    import pickle

    from sim.cell.pathik import PathIKError, track_path
    from sim.robot.model import RobotModel

    model = RobotModel("tool_changer")
    q0 = cell.arm.state().q
    T0 = model.tool_transform(q0)                # in the robot's base frame
    far = T0.copy()
    far[0, 3] += 3.0
    with pytest.raises(PathIKError) as info:
        track_path(model, np.array([T0, T0, far]), q0)
    assert info.value.knot == 2 and "knot 2 of 3" in str(info.value)
    copy = pickle.loads(pickle.dumps(info.value))
    assert copy.knot == 2 and str(copy) == str(info.value)
    start = cell.arm.state().tool_pose           # the same path in the world, through the port
    goal = start.copy()
    goal[0] += 3.0
    where = np.round(goal[:3], 3).tolist()
    with pytest.raises(DeviceError, match=re.escape(f"leaves the arm's reach at {where} m")):
        cell.arm.follow_cartesian_trajectory([0.0, 0.04, 0.08], [start, start, goal])


def test_same_seed_same_result() -> None:
    def run() -> tuple[float, list[float]]:
        with make_sim_cell(seed=3) as c:
            _latch(c, "rail_anchor")
            c.rail.release_brakes()
            goal = c.arm.state().tool_pose
            goal[0] += 0.05
            move_linear(c, goal, "push", speed=0.1)
            return c.rail.state().position, c.arm.state().q.tolist()

    assert run() == run()


def test_state_round_trips_through_json(cell, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    name = _latch(cell, "hexapod", "H1")
    cell.hexapods[name].release_brakes()
    goal = cell.arm.state().tool_pose
    goal[:2] += 0.01
    move_linear(cell, goal, "carry", speed=0.05)
    cell.hexapods[name].engage_brakes()
    state = json.loads(json.dumps(cell.sim_state()))
    with make_sim_cell(state=state) as other:
        a, b = cell.status(), other.status()
        assert b["tool_changer"] == a["tool_changer"]
        assert np.allclose(b["hexapods"]["H1"]["top_pose"], a["hexapods"]["H1"]["top_pose"],
                           atol=1e-9)
        assert np.allclose(b["arm"]["q"], a["arm"]["q"])
        assert b["rail"]["position"] == pytest.approx(a["rail"]["position"])


def test_frames_persist_atomically(tmp_path: Path) -> None:
    path = tmp_path / "frames.json"
    frames = SimFrames({"a": np.array([0, 0, 0, 1.0, 0, 0, 0])}, path)
    frames.set("b", [0.1, 0.2, 0.3, 0.0, 1.0, 0.0, 0.0])
    again = SimFrames({"a": np.array([0, 0, 0, 1.0, 0, 0, 0])}, path)
    assert again.names() == ["a", "b"]
    assert np.allclose(again.get("b")[:3], [0.1, 0.2, 0.3])
    with pytest.raises(NotFound):
        again.get("c")
    with pytest.raises(BadInput):
        again.set("c", [0, 0, 0, 2.0, 0, 0, 0])


def test_config_errors_name_the_key() -> None:
    with pytest.raises(BadInput, match="rail.position"):
        parse_config({"rail": {"position": 5.0}})
    with pytest.raises(BadInput, match="unknown key"):
        parse_config({"rail": {"speed": 1.0}})
    with pytest.raises(BadInput, match="table.index"):
        parse_config({"table": {"index": 7}})


def test_snapshot_is_a_png_within_100_ms(cell, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "cell.png"
    cell.snapshot(out)                           # warm-up (shape caches)
    best = (float("inf"), float("inf"))          # the cost of a picture: best of 3 (a shared
    for _ in range(3):                           # machine may stall any one of them)
        t0 = time.perf_counter()
        timing = cell.snapshot(out)
        best = min(best, (1000.0 * (time.perf_counter() - t0), timing["render_ms"]))
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 2000
    assert best[0] < 100.0 and best[1] < 100.0, best
    import matplotlib.image

    img = matplotlib.image.imread(out)
    assert img.shape[:2] == (240, 320)
    assert float(np.std(img)) > 0.05             # not a blank picture


def test_png_writer_round_trips() -> None:
    import io

    import matplotlib.image

    rgb = np.random.default_rng(0).integers(0, 256, (5, 7, 3), dtype=np.uint8)
    img = matplotlib.image.imread(io.BytesIO(png_bytes(rgb)), format="png")
    assert np.array_equal((img[:, :, :3] * 255).round().astype(np.uint8), rgb)


def test_a_stuck_carriage_trips_the_torque_limit() -> None:
    """With 3 kN of rail friction (a jammed carriage) the push needs more than the joints can
    give: the torque check after a physics step stops the arm and engages the brakes."""
    with make_sim_cell({"rail": {"friction": 3000.0}}) as c:
        _latch(c, "rail_anchor")
        c.rail.release_brakes()
        goal = c.arm.state().tool_pose
        goal[0] -= 0.1
        with pytest.raises(DeviceError):
            move_linear(c, goal, "push", speed=0.1)
        assert "torque limit" in c.arm.state().protective_stop
        assert c.rail.state().brakes_engaged
        assert any(e.kind == "protective_stop" for e in c.drain_events())


def test_the_per_step_leg_bound_is_conservative() -> None:
    """Seeded random plate moves: every margin changes by at most the bound the per-step check
    relies on (length margins by b, angle margins by pi b / (2 d_min) + theta)."""
    from sim.cell.parts import motion_bound
    from sim.hexapod import default_geometry, limit_margins, neutral_top2base
    from skills.rotations import matrix_from_compact_axis_angle

    g = default_geometry()
    top_radius = float(np.max(np.linalg.norm(g.top_joints, axis=1)))
    rng = np.random.default_rng(0)
    for _ in range(200):
        T0 = neutral_top2base(g)
        T0[:3, 3] += rng.uniform(-0.03, 0.03, 3)
        T0[:3, :3] = matrix_from_compact_axis_angle(rng.uniform(-0.2, 0.2, 3))
        T = T0.copy()
        T[:3, 3] += rng.normal(0.0, 0.01, 3)
        T[:3, :3] = matrix_from_compact_axis_angle(rng.normal(0.0, 0.02, 3)) @ T0[:3, :3]
        m0, m1 = limit_margins(g, T0), limit_margins(g, T)
        bound = motion_bound(T0, T, top_radius, g.leg_length[0])
        for kind in m0:
            assert abs(float(m1[kind]) - float(m0[kind])) <= bound + 1e-12, kind


def test_kinematic_fast_path_matches_full_dynamics_in_free_space() -> None:
    """The same free-space motion played back kinematically and tracked with full dynamics
    (``physics.kinematic_free_space: false``) ends at the same flange pose; only the second
    steps the physics."""
    poses = []
    for fast in (True, False):
        with make_sim_cell({"physics": {"kinematic_free_space": fast}}) as c:
            comp = _component(c, "tool", "gripper")
            approach(c, comp.coupling, 0.08, "approach gripper")
            poses.append(c.arm.state().tool_pose)
            assert (c.physics_steps == 0) == fast
    assert np.linalg.norm(poses[0][:3] - poses[1][:3]) < 1e-3
