"""Tool and flow states of the library against the scripted fake cell: every outcome path."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from _state_library_harness import (
    ScriptedOperator,
    drive,
    journal_of,
    make_context,
    put,
    run_ticks,
)

from engine.behaviours.library import (
    Confirm,
    ExchangeFingertips,
    GripperClose,
    GripperOpen,
    Measure,
    MoveCartesianPose,
    PickTool,
    PlaceTool,
    RunScrewProgram,
    SetUserdata,
    ToolChangerCommand,
    Wait,
)
from engine.behaviours.state import Context
from engine.capabilities import FaultInjector

DOWN = [0.0, 1.0, 0.0, 0.0]


def _goto(ctx: Context, xyz: list[float]) -> None:
    put(ctx, "_here", "cartesian_pose", {"pose": [*xyz, *DOWN]})
    assert drive(MoveCartesianPose("go", {"skill": "_here"}), ctx) == "done"


def _with_tool(tmp_path: Path, tool: str) -> Context:
    ctx = make_context(tmp_path)
    assert drive(PickTool("pick", {"tool": tool}), ctx) == "done"
    assert ctx.cell.tool_changer.state().attached == tool
    return ctx


# -- tools ----------------------------------------------------------------------------------
def test_pick_and_place_tool(tmp_path: Path) -> None:
    ctx = _with_tool(tmp_path, "gripper")
    assert drive(PlaceTool("place", {"tool": "gripper"}), ctx) == "done"
    assert ctx.cell.tool_changer.state().attached == ""
    assert ctx.cell.status()["tools"]["gripper"]["docked"]
    reports = [r["report"]["program"] for r in journal_of(ctx).of("program")]
    assert reports == ["pick_tool", "place_tool"]


def test_pick_unknown_tool_and_place_unmounted_tool_fail(tmp_path: Path) -> None:
    ctx = make_context(tmp_path)
    assert drive(PickTool("pick", {"tool": "wrench"}), ctx) == "failed"
    assert drive(PlaceTool("place", {"tool": "gripper"}), ctx) == "failed"
    errors = [r["error"] for r in journal_of(ctx).of("state_failed")]
    assert "wrench" in errors[0] and "not mounted" in errors[1]


def test_pick_tool_lock_fault_fails(tmp_path: Path) -> None:
    ctx = make_context(tmp_path)
    assert isinstance(ctx.cell, FaultInjector)
    ctx.cell.inject_fault("lock_fails")
    assert drive(PickTool("pick", {"tool": "gripper"}), ctx) == "failed"
    assert journal_of(ctx).of("state_failed")[0]["device"] == "tool_changer"


def test_preempt_pick_tool_leaves_arm_still(tmp_path: Path) -> None:
    ctx = make_context(tmp_path)
    state = PickTool("pick", {"tool": "gripper"})
    assert run_ticks(state, ctx, 30) is None
    state.preempt(ctx)
    state.on_exit(ctx)
    assert not ctx.cell.arm.state().moving


def test_gripper_grasp_release_and_empty(tmp_path: Path) -> None:
    ctx = _with_tool(tmp_path, "gripper")
    assert drive(GripperOpen("open", {}), ctx) == "done"
    assert drive(GripperClose("close", {"expect": "X07"}), ctx) == "empty"   # nothing there
    assert drive(GripperOpen("open", {"width": 0.06}), ctx) == "done"
    assert ctx.cell.gripper.state().width == pytest.approx(0.06)
    _goto(ctx, [0.45, -0.25, 0.2])
    assert drive(GripperClose("close", {"expect": "X07", "force": 30.0}), ctx) == "done"
    assert ctx.cell.gripper.state().holding == "X07"
    assert drive(GripperOpen("open", {}), ctx) == "done"
    assert ctx.cell.gripper.state().holding == ""


def test_gripper_slip_fails(tmp_path: Path) -> None:
    ctx = _with_tool(tmp_path, "gripper")
    assert drive(GripperOpen("open", {}), ctx) == "done"
    _goto(ctx, [0.45, -0.25, 0.2])
    assert isinstance(ctx.cell, FaultInjector)
    ctx.cell.inject_fault("gripper_slips")
    assert drive(GripperClose("close", {}), ctx) == "failed"
    assert "slipped" in journal_of(ctx).of("state_failed")[0]["error"]


def test_gripper_without_tool_fails(tmp_path: Path) -> None:
    ctx = make_context(tmp_path)
    assert drive(GripperOpen("open", {}), ctx) == "failed"


def test_fingertip_exchange(tmp_path: Path) -> None:
    ctx = _with_tool(tmp_path, "gripper")
    assert drive(ExchangeFingertips("tips", {"fingertips": "x07"}), ctx) == "failed"  # not there
    _goto(ctx, [0.35, 0.45, 0.3])
    assert drive(ExchangeFingertips("tips", {"fingertips": "x07"}), ctx) == "done"
    assert ctx.cell.gripper.state().fingertips == "x07"
    assert run_ticks(ExchangeFingertips("tips", {"fingertips": "x07"}), ctx, 1) == "done"


def test_tool_changer_commands_and_interlocks(tmp_path: Path) -> None:
    ctx = make_context(tmp_path)
    assert drive(ToolChangerCommand("air", {"action": "air_off"}), ctx) == "done"
    assert drive(ToolChangerCommand("lock", {"action": "lock"}), ctx) == "failed"   # no air
    assert "air" in journal_of(ctx).of("state_failed")[0]["error"].lower()
    assert drive(ToolChangerCommand("air", {"action": "air_on"}), ctx) == "done"
    assert ctx.cell.tool_changer.state().air
    assert drive(ToolChangerCommand("lock", {"action": "lock", "expect": "gripper"}),
                 ctx) == "nothing_attached"
    assert drive(ToolChangerCommand("unlock", {"action": "unlock"}), ctx) == "done"
    assert drive(ToolChangerCommand("air", {"action": "air_off"}), ctx) == "done"
    assert not ctx.cell.tool_changer.state().air


def test_screw_program_done_and_short_screw_fails(tmp_path: Path) -> None:
    ctx = _with_tool(tmp_path, "screwdriver")
    args = {"mode": "torque", "target": 2.0, "limit": 20.0, "result_key": "s1"}
    assert drive(RunScrewProgram("screw", args), ctx) == "done"
    assert ctx.userdata["s1"]["ok"] and ctx.userdata["s1"]["torque"] == pytest.approx(2.0)
    assert drive(RunScrewProgram("screw", {"mode": "angle", "target": 12.0, "limit": 5.0}),
                 ctx) == "done"
    assert ctx.userdata["screw_result"]["angle"] == pytest.approx(12.0)
    assert isinstance(ctx.cell, FaultInjector)
    ctx.cell.inject_fault("screw_short")
    assert drive(RunScrewProgram("screw", args), ctx) == "failed"
    assert "Screw failed" in journal_of(ctx).of("state_failed")[0]["error"]
    assert drive(RunScrewProgram("screw", {**args, "limit": 5.0}), ctx) == "failed"  # not reached


def test_preempt_screw_cancels(tmp_path: Path) -> None:
    ctx = _with_tool(tmp_path, "screwdriver")
    state = RunScrewProgram("screw", {"target": 2.0, "limit": 20.0, "speed": 2.0})
    assert run_ticks(state, ctx, 10) is None
    state.preempt(ctx)
    assert not ctx.cell.screwdriver.state().running


# -- flow -----------------------------------------------------------------------------------
def test_wait_takes_cell_time(tmp_path: Path) -> None:
    ctx = make_context(tmp_path)
    t0 = ctx.cell.clock.now()
    assert drive(Wait("w", {"seconds": 1.5}), ctx, dt=0.1) == "done"
    assert ctx.cell.clock.now() - t0 == pytest.approx(1.5, abs=0.11)
    assert Wait.LOOP_SAFE


def test_confirm_confirmed_rejected_and_waiting(tmp_path: Path) -> None:
    op = ScriptedOperator([(3, True), (0, False)])
    ctx = make_context(tmp_path, operator=op)
    state = Confirm("ask", {"message": "Is the housing seated?"})
    assert run_ticks(state, ctx, 3) is None          # still waiting for the answer
    assert state.tick(ctx, False) == "confirmed"
    assert drive(Confirm("ask", {"message": "Again?"}), ctx) == "rejected"
    assert op.messages == ["Is the housing seated?", "Again?"]


def test_confirm_without_a_terminal_fails_at_once(tmp_path: Path) -> None:
    from engine.behaviours.operator import HeadlessOperator

    ctx = make_context(tmp_path)
    ctx.operator = HeadlessOperator()
    assert run_ticks(Confirm("ask", {"message": "Seated?"}), ctx, 1) == "failed"
    assert "--autonomy" in journal_of(ctx).of("state_failed")[0]["error"]


def test_set_userdata(tmp_path: Path) -> None:
    ctx = make_context(tmp_path)
    assert drive(SetUserdata("s", {"values": {"variant": "X07", "n": 2}}), ctx) == "done"
    assert ctx.userdata == {"variant": "X07", "n": 2}
    assert drive(SetUserdata("s", {"values": [1, 2]}), ctx) == "failed"


def test_measure_records_kpis(tmp_path: Path) -> None:
    ctx = make_context(tmp_path)
    lim = {"lsl": 10.5, "usl": 11.5, "unit": "mm", "target": 11.0}
    assert drive(Measure("m", {"kpi": "heat_shield", "value": 11.02, **lim}), ctx) == "ok"
    assert drive(Measure("m", {"kpi": "heat_shield", "value": 12.0, **lim}), ctx) == "nok"
    ctx.userdata["screw_result"] = {"angle": 13.4}
    assert drive(Measure("m", {"kpi": "turns", "source": "userdata", "key": "screw_result.angle",
                               "scale": 1 / (2 * np.pi)}), ctx) == "ok"
    assert drive(Measure("m", {"kpi": "screw_z", "source": "flange_z", "scale": 1000.0,
                               "offset": -480.0, "lsl": 19.0, "usl": 21.0}), ctx) == "ok"
    put(ctx, "datum", "cartesian_pose", {"pose": [0.0, 0.0, 0.489, *DOWN]})
    assert drive(Measure("m", {"kpi": "height", "source": "flange_z", "datum": "datum",
                               "scale": 1000.0, "lsl": 10.5, "usl": 11.5}), ctx) == "ok"
    assert journal_of(ctx).of("kpi")[-1]["value"] == pytest.approx(11.0)
    journal_of(ctx).entries = [e for e in journal_of(ctx).entries if e[1].get("name") != "height"]
    assert drive(Measure("m", {"kpi": "lwr_drive", "value": True}), ctx) == "ok"
    assert drive(Measure("m", {"kpi": "bulb", "value": False}), ctx) == "nok"
    recs = journal_of(ctx).of("kpi")
    assert [r["ok"] for r in recs] == [True, False, True, True, True, False]
    assert recs[0] == {"name": "heat_shield", "state": "m", "unit": "mm", "lsl": 10.5,
                       "usl": 11.5, "target": 11.0, "value": 11.02, "binary": False, "ok": True}
    assert recs[2]["value"] == pytest.approx(13.4 / (2 * np.pi))
    assert recs[3]["value"] == pytest.approx(20.0)                 # flange at z = 0.5 m
    assert recs[4]["binary"] and recs[4]["value"] == 1.0
    assert ctx.userdata["kpis"]["heat_shield"] == 12.0


@pytest.mark.parametrize("args", [
    {"kpi": "k"},                                             # no value
    {"kpi": "k", "source": "userdata", "key": "missing"},
    {"kpi": "k", "value": "eleven"},
    {"kpi": "k", "value": float("nan")},
])
def test_measure_without_a_value_fails(tmp_path: Path, args: dict) -> None:
    ctx = make_context(tmp_path)
    assert drive(Measure("m", args), ctx) == "failed"
    assert journal_of(ctx).of("kpi") == []
    assert journal_of(ctx).of("state_failed")
