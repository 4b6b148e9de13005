"""Reconfiguration programs taught by guidance (thesis 3.2) in the simulated cell: taught with
the teaching procedure and hand-guiding nudges, saved, then run, each reproduces the taught
final pose (rail within 1 mm, table at its index, top plate within 1 mm / 0.5 deg), from where
the part is when it runs; a hexapod path beyond the leg limits is refused before anything
moves. One simulated cell for the module."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from engine.errors import BadInput, InterlockError
from engine.operations.teach_program import ProgramTeaching
from engine.programs import move_rail, turn_table
from engine.programs.moves import approach, find_component, latch, pose_distance, withdraw
from engine.programs.passive import APPROACH
from engine.programs.taught import TaughtProgram, run_taught
from sim.cell import make_sim_cell


@pytest.fixture(scope="module")
def cell() -> Iterator[Any]:
    c = make_sim_cell(config=None, seed=0)
    yield c
    c.close()


@pytest.fixture(autouse=True)
def ready(cell: Any) -> None:
    """Every test starts from the ready configuration with a free tool changer."""
    if cell.tool_changer.state().locked:
        cell.tool_changer.unlock()
    if cell.arm.state().gravity_compensation:
        cell.arm.set_gravity_compensation(False)
    cell.go_ready()


def _nudge(cell: Any, twist: np.ndarray, steps: int) -> None:
    """Hand guiding: ``steps`` nudges of ``twist`` (6,) in gravity compensation."""
    cell.arm.set_gravity_compensation(True)
    try:
        for _ in range(steps):
            cell.arm.guide_cartesian(twist)
            cell.clock.sleep(0.01)
    finally:
        cell.arm.set_gravity_compensation(False)


def _teach(cell: Any, part: str, guide: Any) -> TaughtProgram:
    """Teach ``part`` as an operator does: to the coupling, latch, A, release, guide, engage,
    A, unlatch, back off."""
    t = ProgramTeaching(cell, part)
    comp = next(c for c in cell.components() if c.name == t.coupling)
    cell.tool_changer.set_air(True)
    approach(cell, comp.coupling, APPROACH, "guide to the coupling")
    latch(cell, comp.name)
    assert t.step().key == "record_initial"
    t.record()
    t.toggle_brakes()
    assert t.step().key == "guide_part"
    guide(cell)
    t.toggle_brakes()
    assert t.step().key == "record_final"
    t.record()
    cell.tool_changer.unlock()
    withdraw(cell, APPROACH)
    assert t.step().key == "finish" and t.step().can_save
    return t.program()


def test_rail_program_taught_by_guidance_reproduces_the_taught_position(cell: Any) -> None:
    axis = np.asarray(cell.status()["rail"]["axis"], dtype=np.float64)
    start = cell.rail.state().position
    prog = _teach(cell, "rail", lambda c: _nudge(c, np.r_[0.002 * axis, 0, 0, 0], 50))
    assert prog.final.value[0] == pytest.approx(start + 0.1, abs=2e-3)
    move_rail(cell, start)                                  # back where it was taught from
    assert run_taught(cell, TaughtProgram.from_payload(prog.to_payload()), name="rail_b").ok
    assert abs(cell.rail.state().position - prog.final.value[0]) <= 1e-3
    move_rail(cell, start)


def test_table_program_taught_by_guidance_ends_at_its_index(cell: Any) -> None:
    ts = cell.table.state()
    angles = cell.status()["table"]["index_angles"]
    target = (ts.index + 1) % len(angles)
    handle = find_component(cell, kind="table_handle")
    centre = np.asarray(cell.status()["table"]["centre"], dtype=np.float64)
    radius = float(np.linalg.norm(handle.coupling[:2] - centre[:2]))

    def guide(c: Any) -> None:
        c.arm.set_gravity_compensation(True)
        try:
            for _ in range(400):
                left = angles[target] - c.table.state().angle
                if abs(left) < 2e-4:
                    break
                pos = c.arm.state().tool_pose[:3] - centre
                tangent = np.cross([0.0, 0.0, 1.0], pos)
                tangent /= np.linalg.norm(tangent)
                step = float(np.clip(left * radius, -0.003, 0.003))
                c.arm.guide_cartesian(np.r_[step * tangent, 0, 0, 0])
        finally:
            c.arm.set_gravity_compensation(False)

    prog = _teach(cell, "table", guide)
    assert prog.final_index == target
    turn_table(cell, ts.index)
    assert run_taught(cell, prog, name="table_next").ok
    after = cell.table.state()
    assert after.index == target and after.plungers_engaged
    turn_table(cell, ts.index)


def test_hexapod_program_taught_by_guidance_reproduces_the_plate_pose(cell: Any) -> None:
    name = sorted(cell.hexapods)[0]
    top0 = cell.hexapods[name].state().top_pose.copy()
    twist = np.r_[0.0005, 0.0, 0.0, 0.0, 0.0, np.radians(0.2)]   # 5 mm, 2 deg in 10 nudges
    prog = _teach(cell, name, lambda c: _nudge(c, twist, 10))
    d, a = pose_distance(prog.initial.value, prog.final.value)
    assert d == pytest.approx(0.005, abs=1.5e-3) and np.degrees(a) == pytest.approx(2.0, abs=0.5)
    back = TaughtProgram(name, "hexapod", name, prog.final, prog.initial)
    assert run_taught(cell, back, name="plate_back").ok          # to where it was taught from
    assert run_taught(cell, prog, name="plate").ok
    d, a = pose_distance(cell.hexapods[name].state().top_pose, prog.final.value)
    assert d <= 1e-3 and np.degrees(a) <= 0.5
    assert run_taught(cell, back, name="plate_back").ok
    d, a = pose_distance(cell.hexapods[name].state().top_pose, top0)
    assert d <= 1e-3


def test_guiding_a_plate_beyond_its_legs_is_refused_and_nothing_moves(cell: Any) -> None:
    name = sorted(cell.hexapods)[0]
    t = ProgramTeaching(cell, name)
    comp = next(c for c in cell.components() if c.name == t.coupling)
    cell.tool_changer.set_air(True)
    approach(cell, comp.coupling, APPROACH, "guide to the coupling")
    latch(cell, comp.name)
    t.record()
    t.toggle_brakes()
    top = cell.hexapods[name].state().top_pose.copy()
    cell.arm.set_gravity_compensation(True)
    try:
        with pytest.raises(InterlockError):
            cell.arm.guide_cartesian(np.r_[0.0, 0.0, 0.2, 0.0, 0.0, 0.0])
    finally:
        cell.arm.set_gravity_compensation(False)
    assert np.allclose(cell.hexapods[name].state().top_pose, top)
    t.toggle_brakes()
    cell.tool_changer.unlock()
    withdraw(cell, APPROACH)


def test_a_taught_plate_pose_beyond_the_legs_is_refused_before_moving(cell: Any) -> None:
    name = sorted(cell.hexapods)[0]
    top = cell.hexapods[name].state().top_pose.copy()
    comp = find_component(cell, kind="hexapod", name=name)
    lifted = top.copy()
    lifted[2] += 0.2
    from engine.programs.moves import compose_poses, invert_pose
    from engine.programs.taught import TaughtPose

    flange = compose_poses(lifted, compose_poses(invert_pose(top), comp.coupling))
    prog = TaughtProgram(name, "hexapod", name, TaughtPose(comp.coupling, top),
                         TaughtPose(flange, lifted))
    q0 = cell.arm.state().q.copy()
    with pytest.raises(BadInput, match="no path from its top plate to the taught pose"):
        run_taught(cell, prog, name="lift")
    assert np.allclose(cell.hexapods[name].state().top_pose, top)
    assert np.allclose(cell.arm.state().q, q0)
