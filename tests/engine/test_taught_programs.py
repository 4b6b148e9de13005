"""Reconfiguration programs taught by guidance (thesis 3.2) on the scripted fake cell: the
stored kind, the generated seven-step program, the teaching procedure and the behaviour state.

The guided part of a teaching (moving a released part by hand) is covered against every cell
in tests/cell_contract/test_guided_reconfiguration.py and end to end, through the teaching
procedure, in tests/sim/test_taught_programs_sim.py.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from _state_library_harness import drive, journal_of, make_context, put
from hypothesis import given, settings
from hypothesis import strategies as st

from engine import programs
from engine.behaviours.library import TaughtReconfiguration
from engine.errors import BadInput, Conflict, InterlockError, NotFound, SchemaError
from engine.fake import default_fake_cell
from engine.operations import teach
from engine.operations.reconfigure import load_program, run_program
from engine.operations.teach_program import (
    KeptTeaching,
    ProgramTeaching,
    prepare_program,
    teachable_parts,
)
from engine.programs.moves import approach, find_component, latch
from engine.programs.taught import STEPS, TaughtPose, TaughtProgram, run_taught
from engine.store import SkillStore, check_payload
from engine.workspace import Workspace


def _rail_program(cell: Any, to: float) -> TaughtProgram:
    anchor = find_component(cell, kind="rail_anchor")
    p0 = cell.rail.state().position
    return TaughtProgram("rail", "rail", anchor.name,
                         TaughtPose(anchor.coupling, np.array([p0])),
                         TaughtPose(anchor.coupling, np.array([to])))


def _plate_program(cell: Any, name: str, delta: list[float]) -> TaughtProgram:
    comp = find_component(cell, kind="hexapod", name=name)
    top = np.asarray(cell.hexapods[name].state().top_pose, dtype=np.float64)
    goal = top.copy()
    goal[:3] += delta
    flange_goal = programs.moves.compose_poses(
        goal, programs.moves.compose_poses(programs.moves.invert_pose(top), comp.coupling))
    return TaughtProgram(name, "hexapod", name, TaughtPose(comp.coupling, top),
                         TaughtPose(flange_goal, goal))


def _latched(cell: Any, kind: str, name: str = "") -> None:
    comp = find_component(cell, kind=kind, name=name)  # type: ignore[arg-type]
    cell.tool_changer.set_air(True)
    approach(cell, comp.coupling, 0.08, "approach")
    latch(cell, comp.name)


# -- the stored form --------------------------------------------------------------------------
def test_payload_round_trips_and_the_store_checks_it() -> None:
    cell = default_fake_cell()
    prog = _rail_program(cell, 0.38)
    payload = prog.to_payload()
    check_payload("reconfiguration", payload)
    back = TaughtProgram.from_payload(payload)
    assert back.to_payload() == payload
    assert payload["steps"] == list(STEPS) and len(STEPS) == 7


@pytest.mark.parametrize("change, message", [
    ({"part_kind": "crane"}, "part_kind must be one of"),
    ({"part": "table"}, "a rail program's part is 'rail'"),
    ({"initial": {"flange": [0, 0, 0, 1, 0, 0, 0], "value": [0.1, 0.2]}}, "must hold 1"),
    ({"final": {"flange": [0, 0, 0, 2, 0, 0, 0], "value": [0.1]}}, "unit quaternion"),
    ({"approach_distance": 5.0}, "approach_distance must be in"),
])
def test_malformed_payloads_are_refused_with_what_is_wrong(change: dict[str, Any],
                                                           message: str) -> None:
    payload = {**_rail_program(default_fake_cell(), 0.38).to_payload(), **change}
    with pytest.raises(SchemaError, match=message):
        check_payload("reconfiguration", payload)


@settings(max_examples=40, deadline=None)
@given(value=st.floats(-1e6, 1e6), speed=st.floats(0.0, 2.0),
       approach_distance=st.floats(0.001, 0.3))
def test_any_valid_rail_payload_round_trips(value: float, speed: float,
                                            approach_distance: float) -> None:
    pose = [0.1, 0.2, 0.3, 1.0, 0.0, 0.0, 0.0]
    prog = TaughtProgram("rail", "rail", "rail_anchor", TaughtPose(np.array(pose), np.array([0.0])),
                         TaughtPose(np.array(pose), np.array([value])),
                         approach_distance=approach_distance, speed=speed)
    check_payload("reconfiguration", prog.to_payload())
    assert TaughtProgram.from_payload(prog.to_payload()).to_payload() == prog.to_payload()


# -- the generated program ------------------------------------------------------------------------
def test_rail_program_runs_the_seven_steps_to_the_taught_position() -> None:
    cell = default_fake_cell()
    report = run_taught(cell, _rail_program(cell, 0.38), name="rail_b v1")
    assert report.ok and report.program == "program rail_b v1"
    assert [s.name for s in report.steps] == [
        "prepare tool changer", "approach anchor", "latch", "release brakes", "push base",
        "engage brakes", "unlatch", "withdraw"]
    assert cell.rail.state().position == pytest.approx(0.38, abs=1e-3)
    assert cell.rail.state().brakes_engaged and not cell.tool_changer.state().locked
    again = run_taught(cell, _rail_program(cell, 0.38), name="rail_b v1")
    assert [s.name for s in again.steps] == ["prepare tool changer"]      # there: check only


def test_a_program_runs_from_where_the_part_is_now() -> None:
    cell = default_fake_cell()
    prog = _rail_program(cell, 0.38)
    programs.move_rail(cell, 0.25)                       # somebody moved it since teaching
    assert run_taught(cell, prog, name="rail_b").ok
    assert cell.rail.state().position == pytest.approx(0.38, abs=1e-3)


def test_table_program_turns_to_the_taught_index_from_any_index() -> None:
    cell = default_fake_cell()
    handle = find_component(cell, kind="table_handle")
    angles = cell.status()["table"]["index_angles"]
    a0 = cell.table.state().angle
    prog = TaughtProgram("table", "table", handle.name, TaughtPose(handle.coupling,
                                                                   np.array([a0])),
                         TaughtPose(handle.coupling, np.array([angles[1]])), final_index=1)
    programs.turn_table(cell, 2)                         # the handle is elsewhere now
    assert run_taught(cell, prog, name="table_1").ok
    ts = cell.table.state()
    assert ts.index == 1 and ts.plungers_engaged


def test_hexapod_program_reaches_the_taught_plate_pose() -> None:
    cell = default_fake_cell()
    name = sorted(cell.hexapods)[0]
    prog = _plate_program(cell, name, [0.005, 0.0, 0.004])
    report = run_taught(cell, prog, name="plate")
    assert report.ok
    d, a = programs.moves.pose_distance(cell.hexapods[name].state().top_pose, prog.final.value)
    assert d <= 1e-3 and a <= np.radians(0.5)
    assert report.check(f"{name}: min leg margin").ok


def test_hexapod_program_beyond_the_legs_is_refused_before_anything_moves() -> None:
    cell = default_fake_cell()
    name = sorted(cell.hexapods)[0]
    before = cell.hexapods[name].state().top_pose.copy()
    q0 = cell.arm.state().q.copy()
    with pytest.raises(BadInput, match="leaves the leg limits"):
        run_taught(cell, _plate_program(cell, name, [0.0, 0.0, 0.2]), name="lift")
    assert np.allclose(cell.hexapods[name].state().top_pose, before)
    assert np.allclose(cell.arm.state().q, q0)


def test_a_moved_component_frame_refuses_the_program_before_moving() -> None:
    cell = default_fake_cell()
    prog = _rail_program(cell, 0.38)
    shifted = prog.initial.flange.copy()
    shifted[1] += 0.02
    stale = TaughtProgram("rail", "rail", prog.coupling, TaughtPose(shifted, prog.initial.value),
                          prog.final)
    with pytest.raises(BadInput, match="teach program rail_b again"):
        run_taught(cell, stale, name="rail_b")
    assert cell.rail.state().position == pytest.approx(prog.initial.value[0])


def test_a_program_for_a_hexapod_the_cell_lacks_is_not_found() -> None:
    cell = default_fake_cell()
    name = sorted(cell.hexapods)[0]
    prog = _plate_program(cell, name, [0.005, 0.0, 0.0])
    other = TaughtProgram("hexapod_99", "hexapod", "hexapod_99", prog.initial, prog.final)
    with pytest.raises(NotFound, match="hexapod_99"):
        run_taught(cell, other, name="x")


# -- the teaching procedure -------------------------------------------------------------------
def test_teaching_steps_follow_the_cell_and_refuse_out_of_order() -> None:
    cell = default_fake_cell()
    assert teachable_parts(cell) == ["rail", "table", *sorted(cell.hexapods)]
    t = ProgramTeaching(cell, "rail")
    assert t.step().key == "latch"
    with pytest.raises(BadInput, match="nothing to record now"):
        t.record()
    _latched(cell, "rail_anchor")
    assert t.step().key == "record_initial"
    with pytest.raises(BadInput, match="record the initial pose first"):
        t.toggle_brakes()
    assert cell.rail.state().brakes_engaged
    t.record()
    assert t.step().key == "release"
    assert t.toggle_brakes() == "the rail's brakes released"
    assert not cell.rail.state().brakes_engaged and t.step().key == "guide_part"
    cell.safe_stop()                                     # elsewhere: a safe stop engages them
    assert cell.rail.state().brakes_engaged
    assert t.step().key == "release"                     # the part did not move: release again
    with pytest.raises(BadInput, match="record the initial and the final pose first"):
        t.program()
    t.final = t.initial                                  # recorded without moving
    with pytest.raises(BadInput, match="did not move"):
        t.program()


def test_unlatching_with_the_brakes_released_is_refused_by_the_interlock() -> None:
    cell = default_fake_cell()
    t = ProgramTeaching(cell, "rail")
    _latched(cell, "rail_anchor")
    t.record()
    t.toggle_brakes()
    with pytest.raises(InterlockError):
        cell.tool_changer.unlock()
    assert t.latched()


def test_unknown_part_is_not_found() -> None:
    with pytest.raises(NotFound, match="programs can be taught for"):
        ProgramTeaching(default_fake_cell(), "crane")


def test_a_teaching_in_progress_is_kept_and_comes_back(tmp_path: Path) -> None:
    cell = default_fake_cell()
    ws = Workspace(tmp_path)
    t = ProgramTeaching(cell, "rail")
    _latched(cell, "rail_anchor")
    t.record()
    kept = KeptTeaching(ws)
    kept.keep(t)
    back = kept.load(cell)
    assert back is not None and back.initial is not None
    assert np.allclose(back.initial.flange, t.initial.flange)  # type: ignore[union-attr]
    assert back.step().key == "release"
    kept.path.write_text("{not json")
    assert kept.load(cell) is None and kept.path.with_name(kept.path.name + ".bad").exists()
    kept.drop()


# -- stored by name, overwritten, used by a behaviour --------------------------------------------
def _taught_store(tmp_path: Path, cell: Any, name: str, to: float) -> SkillStore:
    store = SkillStore(tmp_path / "store")
    t = ProgramTeaching(cell, "rail")
    prog = _rail_program(cell, to)
    t.initial, t.final = prog.initial, prog.final
    prepared = prepare_program(store, name, t, robot="fake", description="to station b")
    teach.commit(store, prepared, None if prepared.existing is None
                 else prepared.existing.version)
    return store


def test_saved_program_is_versioned_with_provenance_and_overwrite_needs_the_version(
        tmp_path: Path) -> None:
    cell = default_fake_cell()
    store = _taught_store(tmp_path, cell, "rail_b", 0.38)
    info = store.info("rail_b")
    assert info.kind == "reconfiguration" and info.version == 1
    skill = store.get("rail_b")
    assert skill.provenance is not None and skill.provenance.source == "teach"
    assert skill.provenance.cell_state["part"] == "rail"
    t = ProgramTeaching(cell, "rail")
    prog = _rail_program(cell, 0.42)
    t.initial, t.final = prog.initial, prog.final
    again = prepare_program(store, "rail_b", t)
    assert again.existing is not None and again.existing.version == 1
    with pytest.raises(Conflict):
        teach.commit(store, again, None)
    teach.commit(store, again, 1)
    taught, version = load_program(store, "rail_b")
    assert version == 2 and taught.final.value[0] == pytest.approx(0.42)
    result = run_program(cell, store, "rail_b")
    assert result["report"]["ok"] and result["program"]["version"] == 2
    assert cell.rail.state().position == pytest.approx(0.42, abs=1e-3)


def test_run_program_refuses_another_kind(tmp_path: Path) -> None:
    cell = default_fake_cell()
    store = _taught_store(tmp_path, cell, "rail_b", 0.38)
    from engine.store import Skill

    store.put(Skill("home", "joint_pose", {"q": cell.arm.state().q.tolist()}))
    with pytest.raises(BadInput, match="not a taught reconfiguration program"):
        run_program(cell, store, "home")


def test_behaviour_state_runs_the_program_by_name_and_follows_a_reteach(tmp_path: Path) -> None:
    ctx = make_context(tmp_path)
    prog = _rail_program(ctx.cell, 0.38)
    put(ctx, "rail_b", "reconfiguration", prog.to_payload())
    assert drive(TaughtReconfiguration("go", {"program": "rail_b"}), ctx) == "done"
    assert ctx.cell.rail.state().position == pytest.approx(0.38, abs=1e-3)
    assert ctx.userdata["rail_position"] == pytest.approx(0.38, abs=1e-3)
    (rep,) = journal_of(ctx).of("program")
    assert rep["report"]["program"].startswith("program rail_b v")
    put(ctx, "rail_b", "reconfiguration", _rail_program(ctx.cell, 0.30).to_payload())
    assert drive(TaughtReconfiguration("go", {"program": "rail_b"}), ctx) == "done"
    assert ctx.cell.rail.state().position == pytest.approx(0.30, abs=1e-3)


def test_behaviour_state_refuses_a_skill_of_another_kind(tmp_path: Path) -> None:
    ctx = make_context(tmp_path)
    put(ctx, "home", "joint_pose", {"q": ctx.cell.arm.state().q.tolist()})
    with pytest.raises(BadInput, match="accepts \\['reconfiguration'\\]"):
        TaughtReconfiguration("go", {"program": "home"}).setup(ctx)


def test_approach_moves_onto_the_coupling_and_refuses_what_it_cannot_do() -> None:
    cell = default_fake_cell()
    t = ProgramTeaching(cell, "rail")
    cell.arm.set_gravity_compensation(True)
    with pytest.raises(BadInput, match="switch hand guiding off first"):
        t.approach()
    cell.arm.set_gravity_compensation(False)
    assert "lock the tool changer (switch 2)" in t.approach()
    comp = find_component(cell, kind="rail_anchor")
    d, a = programs.moves.pose_distance(cell.arm.state().tool_pose, comp.coupling)
    assert d < 1e-3 and a < 1e-3
    assert "(or n: the arm moves there)" in t.step().instruction
    cell.tool_changer.lock()
    assert t.latched() and t.step().key == "record_initial"
    with pytest.raises(BadInput, match="already locked onto"):
        t.approach()
