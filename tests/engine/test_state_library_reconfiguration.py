"""Reconfiguration states and the step-wise program runner against the scripted fake cell."""

from __future__ import annotations

import json
import threading
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from _state_library_harness import drive, journal_of, make_context, run_ticks

from engine import programs
from engine.behaviours.library import (
    MoveRail,
    ProgramRunner,
    ReconfigureHexapods,
    TurnTable,
    check_plan,
)
from engine.capabilities import FaultInjector
from engine.errors import BadInput, DeviceFault, NotFound
from engine.fake import default_fake_cell
from skills.ptp import minimum_jerk


def _plan(cell: Any, moves: dict[str, list[float]], duration: float = 2.0) -> dict[str, Any]:
    """A plan in the layout module's format moving each hexapod's top plate by ``moves``."""
    hexapods = []
    t = np.linspace(0.0, duration, 101)
    for name, delta in moves.items():
        top = np.asarray(cell.hexapods[name].state().top_pose)
        s = minimum_jerk([0.0], [1.0], duration, t).y
        poses = np.repeat(top[None, :], t.size, axis=0)
        poses[:, :3] += s * np.asarray(delta)[None, :]
        hexapods.append({"hexapod": name, "valid": True, "route": "direct",
                         "times": t.tolist(), "poses_world": poses.tolist()})
    return {"from": "A", "to": "B", "status": "ok", "hexapods": hexapods}


# -- the runner -----------------------------------------------------------------------------
def test_runner_advances_one_tick_per_step_and_returns_the_result() -> None:
    cell = default_fake_cell()
    seen: list[float] = []

    def program(c: Any) -> str:
        for _ in range(3):
            seen.append(c.clock.now())
            c.clock.sleep(0.1)
        return "ok"

    runner = ProgramRunner(program, cell)
    steps = 0
    while not runner.step():
        steps += 1
        cell.clock.sleep(0.05)          # the executor owns time
    assert runner.result == "ok"
    assert steps == 6                   # each 0.1 s sleep took two 0.05 s ticks
    assert seen == pytest.approx([0.0, 0.1, 0.2])


def test_runner_reraises_program_errors_on_the_state_thread() -> None:
    cell = default_fake_cell()

    def program(c: Any) -> None:
        c.clock.sleep(0.01)
        raise DeviceFault("boom", device="rail")

    runner = ProgramRunner(program, cell)
    assert runner.step() is False
    cell.clock.sleep(0.01)
    with pytest.raises(DeviceFault, match="boom"):
        runner.step()
    assert runner.done


def test_runner_cancel_unwinds_the_program_through_finally() -> None:
    cell = default_fake_cell()
    cleaned = threading.Event()

    def program(c: Any) -> None:
        try:
            while True:
                c.clock.sleep(0.01)
        finally:
            cleaned.set()

    runner = ProgramRunner(program, cell)
    for _ in range(3):
        runner.step()
        cell.clock.sleep(0.01)
    runner.cancel()
    assert cleaned.is_set() and runner.done
    ProgramRunner(program, cell).cancel()     # never started: nothing to do


# -- rail and table -------------------------------------------------------------------------
def test_move_rail_done(tmp_path: Path) -> None:
    ctx = make_context(tmp_path)
    t0 = ctx.cell.clock.now()
    assert drive(MoveRail("rail", {"position": 0.4}), ctx) == "done"
    rail = ctx.cell.rail.state()
    assert rail.position == pytest.approx(0.4, abs=1e-3) and rail.brakes_engaged
    assert not ctx.cell.tool_changer.state().locked
    (rep,) = journal_of(ctx).of("program")
    assert rep["report"]["program"] == "move_rail" and rep["report"]["ok"]
    assert rep["report"]["duration"] == pytest.approx(ctx.cell.clock.now() - t0, abs=0.05)


def test_move_rail_out_of_range_fails_with_reason(tmp_path: Path) -> None:
    ctx = make_context(tmp_path)
    assert drive(MoveRail("rail", {"position": 5.0}), ctx) == "failed"
    assert "outside the rail range" in journal_of(ctx).of("state_failed")[0]["error"]


def test_move_rail_brake_fault_fails_and_leaves_cell_safe(tmp_path: Path) -> None:
    ctx = make_context(tmp_path)
    assert isinstance(ctx.cell, FaultInjector)
    ctx.cell.inject_fault("brake_fails", "rail")
    assert drive(MoveRail("rail", {"position": 0.4}), ctx) == "failed"
    assert journal_of(ctx).of("state_failed")[0]["device"] == "rail"
    assert not ctx.cell.arm.state().moving


def test_preempt_during_push_engages_brakes_and_keeps_latch(tmp_path: Path) -> None:
    ctx = make_context(tmp_path)
    state = MoveRail("rail", {"position": 0.6})
    state.setup(ctx)
    for i in range(2000):                      # tick until the push is under way
        assert state.tick(ctx, i == 0) is None
        if not ctx.cell.rail.state().brakes_engaged:
            break
        ctx.cell.clock.sleep(0.01)
    assert not ctx.cell.rail.state().brakes_engaged
    state.preempt(ctx)
    state.on_exit(ctx)
    assert ctx.cell.rail.state().brakes_engaged
    assert ctx.cell.tool_changer.state().locked      # still latched: nothing dropped
    assert not ctx.cell.arm.state().moving


def test_turn_table_done_and_bad_index_fails(tmp_path: Path) -> None:
    ctx = make_context(tmp_path)
    assert drive(TurnTable("turn", {"index": 2}), ctx) == "done"
    table = ctx.cell.table.state()
    assert table.index == 2 and table.plungers_engaged
    assert drive(TurnTable("turn", {"index": 7}), ctx) == "failed"
    assert "does not exist" in journal_of(ctx).of("state_failed")[0]["error"]


# -- hexapods -------------------------------------------------------------------------------
def test_reconfigure_hexapods_from_userdata_and_file(tmp_path: Path) -> None:
    ctx = make_context(tmp_path)
    plan = _plan(ctx.cell, {"H1": [0.0, 0.01, 0.01], "H2": [0.01, 0.0, 0.0]})
    goal_h1 = np.asarray(plan["hexapods"][0]["poses_world"][-1])
    assert drive(ReconfigureHexapods("reconf", {"plan": plan}), ctx) == "done"
    np.testing.assert_allclose(ctx.cell.hexapods["H1"].state().top_pose[:3], goal_h1[:3],
                               atol=1e-3)
    assert all(h.state().brakes_engaged for h in ctx.cell.hexapods.values())
    assert ctx.userdata["layout"] == "B"
    back = _plan(ctx.cell, {"H1": [0.0, -0.01, -0.01], "H2": [-0.01, 0.0, 0.0]})
    (tmp_path / "back.json").write_text(json.dumps(back))
    ctx.params["workspace"] = str(tmp_path)
    assert drive(ReconfigureHexapods("reconf", {"plan_file": "back.json"}), ctx) == "done"


def test_reconfigure_hexapods_refuses_bad_plans_in_setup(tmp_path: Path) -> None:
    ctx = make_context(tmp_path)
    with pytest.raises(NotFound, match="does not exist"):
        ReconfigureHexapods("r", {"plan_file": str(tmp_path / "none.json")}).setup(ctx)
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(BadInput, match="not JSON"):
        ReconfigureHexapods("r", {"plan_file": str(tmp_path / "bad.json")}).setup(ctx)
    with pytest.raises(BadInput, match="refused"):
        check_plan({"status": "refused", "reason": "legs", "hexapods": []})
    with pytest.raises(BadInput, match="needs plan_file or plan"):
        ReconfigureHexapods("r", {}).setup(ctx)
    plan = _plan(ctx.cell, {"H1": [0.0, 0.0, 0.01]})
    plan["hexapods"][0]["hexapod"] = "H9"
    with pytest.raises(NotFound, match="H9"):
        ReconfigureHexapods("r", {"plan": plan}).setup(ctx)


def test_reconfigure_hexapods_over_the_limits_fails(tmp_path: Path) -> None:
    ctx = make_context(tmp_path)
    plan = _plan(ctx.cell, {"H1": [0.0, 0.0, 0.2]})          # a 0.2 m lift exceeds the legs
    assert drive(ReconfigureHexapods("r", {"plan": plan}), ctx) == "failed"
    rec = journal_of(ctx).of("state_failed")[0]
    assert rec["device"] in ("H1", "arm")
    assert ctx.cell.hexapods["H1"].state().brakes_engaged


def test_reconfigure_from_a_stale_layout_fails(tmp_path: Path) -> None:
    ctx = make_context(tmp_path)
    plan = _plan(ctx.cell, {"H1": [0.0, 0.0, 0.01]})
    for row in plan["hexapods"][0]["poses_world"]:
        row[0] += 0.05                                        # not where H1 is
    assert drive(ReconfigureHexapods("r", {"plan": plan}), ctx) == "failed"
    assert "`cell recover`" in journal_of(ctx).of("state_failed")[0]["error"]
    assert "`cell sim hexapods --to WORKPIECE`" in journal_of(ctx).of("state_failed")[0]["error"]


def test_reconfigure_to_a_layout_picks_the_plan_from_the_current_poses(tmp_path: Path) -> None:
    ctx = make_context(tmp_path)
    there = _plan(ctx.cell, {"H1": [0.0, 0.01, 0.0], "H2": [0.0, -0.01, 0.0]})
    there["from"], there["to"] = "X07", "X82"
    back = _plan(ctx.cell, {"H1": [0.0, 0.0, 0.0], "H2": [0.0, 0.0, 0.0]})
    for hp, fwd in zip(back["hexapods"], there["hexapods"], strict=True):
        hp["poses_world"] = fwd["poses_world"][::-1]
    back["from"], back["to"] = "X82", "X07"
    plans = {"plans": [there, back]}
    t0 = ctx.cell.clock.now()
    assert run_ticks(ReconfigureHexapods("r", {"plan": plans, "to": "X07"}), ctx, 1) == "done"
    assert ctx.cell.clock.now() == t0 and ctx.userdata["layout"] == "X07"   # already there
    assert drive(ReconfigureHexapods("r", {"plan": plans, "to": "X82"}), ctx) == "done"
    assert ctx.userdata["layout"] == "X82"
    assert drive(ReconfigureHexapods("r", {"plan": plans, "to": "X07"}), ctx) == "done"
    np.testing.assert_allclose(ctx.cell.hexapods["H1"].state().top_pose[:3],
                               there["hexapods"][0]["poses_world"][0][:3], atol=1e-3)
    with pytest.raises(NotFound, match="X99"):
        ReconfigureHexapods("r", {"plan": plans, "to": "X99"}).setup(ctx)
    with pytest.raises(BadInput, match="say which"):
        ReconfigureHexapods("r", {"plan": plans}).setup(ctx)
    lost = _plan(ctx.cell, {"H1": [0.0, 0.0, 0.01]})
    for row in lost["hexapods"][0]["poses_world"]:
        row[1] += 0.05
    lost["to"] = "X82"
    # No plan of the file starts where the plates are: the cell plans from them itself.
    assert drive(ReconfigureHexapods("r", {"plan": lost, "to": "X82"}), ctx) == "done"
    x82 = ctx.cell.layout_poses()["X82"]
    for name, pose in x82.items():
        np.testing.assert_allclose(ctx.cell.hexapods[name].state().top_pose[:3], pose[:3],
                                   atol=1e-3)


def test_reconfigure_plans_from_plates_left_between_layouts(tmp_path: Path) -> None:
    """A carry interrupted half-way leaves a plate between layouts; the next reconfiguration
    plans from where it is (3.23) and ends in the layout, whichever workpiece it goes to."""
    ctx = make_context(tmp_path)
    state = ReconfigureHexapods("r", {"to": "X82"})
    assert run_ticks(state, ctx, 900) is None            # part of the way (~9 s of ~30 s)
    state.preempt(ctx)
    state.on_exit(ctx)
    assert all(h.state().brakes_engaged for h in ctx.cell.hexapods.values())
    if ctx.cell.tool_changer.state().attached:          # braked, so the latch may open
        ctx.cell.tool_changer.unlock()
        programs.withdraw(ctx.cell, 0.08)
    assert not any(all(np.allclose(ctx.cell.hexapods[n].state().top_pose[:3], p[:3], atol=1e-3)
                       for n, p in poses.items())
                   for poses in ctx.cell.layout_poses().values())          # between layouts
    for goal in ("X07", "X82"):
        assert drive(ReconfigureHexapods("r", {"to": goal}), ctx) == "done"
        for name, pose in ctx.cell.layout_poses()[goal].items():
            np.testing.assert_allclose(ctx.cell.hexapods[name].state().top_pose[:3], pose[:3],
                                       atol=1e-3)
        assert ctx.userdata["layout"] == goal
