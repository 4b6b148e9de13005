"""Reconfiguration programs of engine.programs end to end in the simulation: rail push, table
turn and hexapod reconfiguration X07 -> X82 end within tolerance of their targets; and the
optional capabilities the reconfiguration commands use (recording, reach, hexapod planning)."""

from __future__ import annotations

import json
from importlib.resources import files
from pathlib import Path

import numpy as np
import pytest

from engine.capabilities import (
    Closeable,
    HexapodPlanner,
    MotionRecorder,
    MotionTelemetry,
    Persistable,
    ReachChecker,
    ReadyPose,
    Renderer,
)
from engine.errors import BadInput
from engine.programs import move_rail, reconfigure_hexapods, turn_table
from sim.cell import make_sim_cell
from sim.cell.planning import BASE_TOLERANCE
from sim.robot.params import panda_params


@pytest.fixture(scope="module")
def cell():  # type: ignore[no-untyped-def]
    c = make_sim_cell(config=None, seed=0)
    yield c
    c.close()


def test_the_sim_cell_offers_what_the_reconfiguration_commands_use(cell) -> None:  # type: ignore[no-untyped-def]
    for capability in (MotionRecorder, ReadyPose, ReachChecker, HexapodPlanner, Renderer,
                       Persistable, Closeable):
        assert isinstance(cell, capability), capability.__name__


def test_move_rail_push_and_back(cell) -> None:  # type: ignore[no-untyped-def]
    cell.start_recording()
    report = move_rail(cell, 0.35)
    tel = cell.stop_recording()
    assert report.ok
    assert cell.rail.state().position == pytest.approx(0.35, abs=1e-3)
    assert cell.rail.state().brakes_engaged and not cell.tool_changer.state().locked
    assert isinstance(tel, MotionTelemetry) and cell.stop_recording() is None
    k = len(tel.t)
    assert k > 10 and tel.tau.shape == (k, 7) and tel.rail.shape == (k,)
    np.testing.assert_allclose(tel.tau_limit, panda_params().effort)
    assert np.abs(tel.tau).max() < 87.0
    assert tel.rail[0] == pytest.approx(0.55, abs=2e-3) and tel.rail[-1] == pytest.approx(
        0.35, abs=2e-3)
    assert set(tel.leg_limits) == set(cell.hexapods) and not tel.legs   # no plate moved
    assert move_rail(cell, 0.55).ok
    assert cell.rail.state().position == pytest.approx(0.55, abs=1e-3)


def test_turn_table_to_each_index(cell) -> None:  # type: ignore[no-untyped-def]
    for k in (1, 2, 0):
        cell.go_ready()
        report = turn_table(cell, k)
        st = cell.table.state()
        assert report.ok and st.index == k and st.plungers_engaged
        assert st.angle == pytest.approx(cell.status()["table"]["index_angles"][k], abs=1e-9)


def test_reconfigure_hexapods_x07_to_x82(cell) -> None:  # type: ignore[no-untyped-def]
    routes = cell.plan_hexapods("X82")
    assert (routes.start, routes.goal) == ("X07", "X82")
    plan = routes.plan
    cell.go_ready()
    tel = cell.record(True)
    report = reconfigure_hexapods(cell, plan)
    cell.record(False)
    assert report.ok
    for name, (_, poses) in plan.items():
        st = cell.hexapods[name].state()
        assert st.brakes_engaged
        assert np.linalg.norm(st.top_pose[:3] - poses[-1, :3]) < 2e-3
        assert tel.min_margin[name] > 0.0
        assert len(tel.legs[name]) > 10


def test_reach_from_where_the_base_is(cell) -> None:  # type: ignore[no-untyped-def]
    here = cell.arm.state().tool_pose
    far = here.copy()
    far[:3] += [3.0, 0.0, 0.0]                       # 3 m beyond the arm's reach
    assert cell.reachable(np.array([here, far])).tolist() == [True, False]


def test_the_planner_plans_the_installed_layout_and_refuses_with_the_reason(
        tmp_path: Path) -> None:
    with make_sim_cell(config=None, seed=0) as c:
        assert c.workpiece == "X07"
        same = c.plan_hexapods("X07")
        assert same.plan == {} and same.base_offset == 0.0
        routes = c.plan_hexapods("X82")
        assert (routes.start, routes.goal) == ("X07", "X82")
        assert set(routes.plan) == set(routes.routes) == set(c.hexapods)
        for name, (t, poses) in routes.plan.items():
            assert poses.shape == (len(t), 7) and routes.margins[name] > 0.0
            np.testing.assert_allclose(poses[0], c.hexapods[name].state().top_pose, atol=2e-3)
        with pytest.raises(BadInput, match=r"'X99' is not in the layout; it has \['X07'"):
            c.plan_hexapods("X99")
        solution = json.loads((files("sim.cell") / "data" / "headlights_solution.json")
                              .read_text(encoding="utf-8"))
        solution["hexapods"][0]["base"][0] += 10 * BASE_TOLERANCE
        moved = tmp_path / "moved.json"
        moved.write_text(json.dumps(solution), encoding="utf-8")
        with pytest.raises(BadInput, match="up to 10.0 mm from the installed ones"):
            c.plan_hexapods("X82", moved)
        doc = c.plan_document("X07", "X82")
        assert doc["status"] == "ok" and all("poses_world" in h for h in doc["hexapods"])
        with pytest.raises(BadInput, match="no reconfiguration X07 -> X99"):
            c.plan_document("X07", "X99")
        with pytest.raises(BadInput, match="expected one of \\['X07', 'X82'\\], got 'X99'"):
            c.set_workpiece("X99")
        c.set_workpiece("X82")
        assert c.workpiece == "X82" and c.status()["workpiece"] == "X82"
        # plans start from the measured plates (still X07's), not from what was recorded
        assert c.plan_hexapods("X07").start == "X07" and c.plan_hexapods("X07").plan == {}
