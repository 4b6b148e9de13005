"""Reconfiguration programs of engine.programs end to end in the simulation: rail push, table
turn and hexapod reconfiguration X07 -> X82 end within tolerance of their targets."""

from __future__ import annotations

import numpy as np
import pytest

from engine.programs import move_rail, reconfigure_hexapods, turn_table
from sim.cell import make_sim_cell
from sim.conventions import pose7_from_transform, transform_from_pose7
from sim.layout.paths import plan_reconfiguration


@pytest.fixture(scope="module")
def cell():  # type: ignore[no-untyped-def]
    c = make_sim_cell(config=None, seed=0)
    yield c
    c.close()


def test_move_rail_push_and_back(cell) -> None:  # type: ignore[no-untyped-def]
    tel = cell.record(True)
    report = move_rail(cell, 0.35)
    cell.record(False)
    assert report.ok
    assert cell.rail.state().position == pytest.approx(0.35, abs=1e-3)
    assert cell.rail.state().brakes_engaged and not cell.tool_changer.state().locked
    assert np.abs(np.asarray(tel.tau)).max() < 87.0
    assert move_rail(cell, 0.55).ok
    assert cell.rail.state().position == pytest.approx(0.55, abs=1e-3)


def test_turn_table_to_each_index(cell) -> None:  # type: ignore[no-untyped-def]
    for k in (1, 2, 0):
        cell.go_ready()
        report = turn_table(cell, k)
        st = cell.table.state()
        assert report.ok and st.index == k and st.plungers_engaged
        assert st.angle == pytest.approx(cell.core.indices[k], abs=1e-9)


def test_reconfigure_hexapods_x07_to_x82(cell) -> None:  # type: ignore[no-untyped-def]
    sc = cell.core.scene
    rp = plan_reconfiguration(sc.problem, sc.solution, "X07", "X82")
    assert rp.status == "ok"
    plan = {}
    for hp in rp.hexapods:
        assert hp.chosen is not None
        plan[hp.hexapod] = (hp.chosen.times, np.array([
            pose7_from_transform(sc.layout2world @ transform_from_pose7(p))
            for p in hp.poses_world()]))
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
