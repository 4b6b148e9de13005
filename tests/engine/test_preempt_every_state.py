"""Preempt and abort in every kind of state leave the cell safe (issue 6, "Tests").

For every state type of the library (:data:`~engine.behaviours.library.STATE_TYPES`) a minimal
behaviour runs on the real fake cell with the real executor. Before the run the cell is put
where that state has work to do (a tool mounted, the flange at a station, a plan that starts at
the current layout); the supervision command (``preempt`` or ``abort``) then arrives through the
store, like ``cell runs preempt``, while the state is active — mid-motion wherever the state
moves something (latched with the brakes released for ``move_rail``, ``turn_table`` and
``reconfigure_hexapods``). The command is sent from inside the executor's own tick sleep
(:class:`TriggerClock`) once the cell shows the state is in the middle of its work, so the
moment is deterministic: no threads, no wall-clock races.

States that finish within one tick (``tool_changer``, ``set_userdata``, ``measure``) are
followed by a ``wait`` state and preempted right after they ended ("between" states).

Afterwards the cell must be safe: every brake engaged, the table plungers engaged (the one
exception: a table stopped between two indices, where plungers cannot engage; the arm then
holds the table through its handle), the arm still and not in a protective stop, no tool
action running, the tool changer either open and empty or latched onto something that cannot
fall or move (a tool, a braked part), and the run journalled as preempted or aborted.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from _behaviour_states import tree

from engine import programs
from engine.behaviours import control
from engine.behaviours.examples import synthetic_plans
from engine.behaviours.executor import Executor, RunOptions, RunResult
from engine.behaviours.journal import list_runs, read_journal
from engine.behaviours.library import STATE_TYPES
from engine.behaviours.operator import OperatorMode
from engine.behaviours.runs import unsafe_reasons
from engine.behaviours.schema import Behaviour
from engine.clock import ManualClock
from engine.fake import FakeCell, default_fake_cell
from engine.ports import MotionStatus, wait
from engine.programs.moves import approach, find_component, move_linear
from engine.programs.taught import TaughtPose, TaughtProgram
from engine.store import Skill, SkillStore
from skills import DMP
from skills.ptp import minimum_jerk

DOWN = [0.0, 1.0, 0.0, 0.0]
#: Cell time [s] the cell is watched after the run: nothing may still move.
SETTLE = 1.0


class TriggerClock(ManualClock):
    """A manual clock whose ``sleep`` (the executor's tick) calls ``hook`` after advancing."""

    def __init__(self) -> None:
        super().__init__()
        self.hook: Callable[[], None] | None = None

    def sleep(self, seconds: float) -> None:
        super().sleep(seconds)
        if self.hook is not None:
            self.hook()


@dataclass
class Trigger:
    """Sends ``command`` to the cell's run once ``when(cell)`` held for ``after`` ticks in a
    row; keeps the cell's status at that moment (evidence that the state was mid-work)."""

    cell: FakeCell
    store: SkillStore
    command: str
    when: Callable[[FakeCell], bool]
    after: int
    seen: int = 0
    snapshot: dict[str, Any] | None = None

    def __call__(self) -> None:
        if self.snapshot is not None:
            return
        self.seen = self.seen + 1 if self.when(self.cell) else 0
        if self.seen >= self.after:
            self.snapshot = self.cell.status()
            control.send_command(self.store.db, self.cell.name, "", self.command, user="tester")


Prepare = Callable[[FakeCell, SkillStore, Path], dict[str, Any]]


def _anything(status: dict[str, Any]) -> bool:
    return True


@dataclass(frozen=True)
class Case:
    """How to exercise one state type.

    ``prepare`` arranges the cell (and store) before the run and returns the state's args;
    ``when`` says the state is in the middle of its work (``after`` ticks in a row);
    ``midway`` checks the cell's status at that moment; ``instant`` states finish in their
    first tick and are followed by a ``wait`` (the command then comes right after them);
    ``journalled`` is a journal kind the state must have written before it was stopped.
    """

    prepare: Prepare
    when: Callable[[FakeCell], bool]
    after: int = 10
    instant: bool = False
    operator: OperatorMode = "none"
    midway: Callable[[dict[str, Any]], bool] = _anything
    journalled: str = ""


# -- preparing the cell -------------------------------------------------------------------
def _wait_motion(cell: FakeCell, motion: Any) -> None:
    assert wait(motion, cell.clock, 30.0, 0.01) is MotionStatus.SUCCEEDED


def _with_tool(cell: FakeCell, tool: str) -> None:
    programs.pick_tool(cell, tool)
    assert cell.tool_changer.state().attached == tool


def _q_goal(cell: FakeCell, store: SkillStore, _: Path) -> dict[str, Any]:
    q = np.asarray(cell.arm.state().q) + 0.4
    store.put(Skill("goal_q", "joint_pose", {"q": q.tolist()}))
    return {"skill": "goal_q", "v_max": 0.4}


def _pose_goal(cell: FakeCell, store: SkillStore, _: Path) -> dict[str, Any]:
    pose = np.asarray(cell.arm.state().tool_pose).copy()
    pose[:3] += [-0.1, 0.1, -0.1]
    store.put(Skill("goal_pose", "cartesian_pose", {"pose": pose.tolist()}))
    return {"skill": "goal_pose", "speed": 0.1}


def _ptp(cell: FakeCell, store: SkillStore, _: Path) -> dict[str, Any]:
    goal = np.asarray(cell.arm.state().q) - 0.3
    store.put(Skill("move", "ptp", {"space": "joint", "goal": goal.tolist(),
                                    "profile": "minimum_jerk", "duration": 2.0}))
    return {"skill": "move"}


def _dmp(cell: FakeCell, store: SkillStore, _: Path) -> dict[str, Any]:
    q0 = np.asarray(cell.arm.state().q)
    t = np.linspace(0.0, 2.0, 201)
    y = minimum_jerk(q0, q0 + np.array([0.3, 0.1, -0.1, 0.2, 0.0, 0.1, 0.3]), 2.0, t).y
    store.put(Skill.from_object("dmp_move", DMP.fit(t, y, 20)))
    return {"skill": "dmp_move", "dt": 0.01}


def _gripper_closed(cell: FakeCell, store: SkillStore, _: Path) -> dict[str, Any]:
    _with_tool(cell, "gripper")
    _wait_motion(cell, cell.gripper.close())              # nothing between the fingers: 0 mm
    assert cell.gripper.state().width == 0.0
    return {}


def _gripper_open(cell: FakeCell, store: SkillStore, _: Path) -> dict[str, Any]:
    _with_tool(cell, "gripper")
    return {"force": 20.0}


def _at_fingertip_station(cell: FakeCell, store: SkillStore, _: Path) -> dict[str, Any]:
    _with_tool(cell, "gripper")
    move_linear(cell, np.array([0.35, 0.45, 0.3, *DOWN]), "to the fingertip station")
    return {"fingertips": "x07"}


def _args(args: dict[str, Any]) -> Prepare:
    """A state that needs nothing of the cell: just its arguments."""
    def prepare(cell: FakeCell, store: SkillStore, _: Path) -> dict[str, Any]:
        return dict(args)
    return prepare


def _place(cell: FakeCell, store: SkillStore, _: Path) -> dict[str, Any]:
    _with_tool(cell, "gripper")
    return {"tool": "gripper"}


def _place_args_none(cell: FakeCell, store: SkillStore, _: Path) -> dict[str, Any]:
    _with_tool(cell, "gripper")
    return {}


def _at_h1_coupling(cell: FakeCell, store: SkillStore, _: Path) -> dict[str, Any]:
    approach(cell, find_component(cell, kind="hexapod", name="H1").coupling, 0.08, "to H1")
    return {"action": "lock", "expect": "H1"}


def _with_screwdriver(cell: FakeCell, store: SkillStore, _: Path) -> dict[str, Any]:
    _with_tool(cell, "screwdriver")
    return {"mode": "torque", "target": 2.0, "limit": 30.0, "speed": 5.0}


def _plans(cell: FakeCell, store: SkillStore, tmp_path: Path) -> dict[str, Any]:
    path = tmp_path / "plans.json"
    path.write_text(json.dumps(synthetic_plans(cell)), encoding="utf-8")
    return {"plan_file": str(path), "to": "X82"}


def _table(cell: FakeCell, store: SkillStore, _: Path) -> dict[str, Any]:
    assert cell.table.state().index == 1
    return {"index": 2}


def _taught_rail(cell: FakeCell, store: SkillStore, _: Path) -> dict[str, Any]:
    anchor = find_component(cell, kind="rail_anchor")
    p0 = cell.rail.state().position
    program = TaughtProgram("rail", "rail", anchor.name,
                            TaughtPose(anchor.coupling, np.array([p0])),
                            TaughtPose(anchor.coupling, np.array([p0 - 0.05])))
    store.put(Skill("rail_taught", "reconfiguration", program.to_payload()))
    return {"program": "rail_taught"}


# -- when a state is mid-work -------------------------------------------------------------
def _arm_moving(cell: FakeCell) -> bool:
    return cell.arm.state().moving


def _width_changing(cell: FakeCell) -> bool:
    return 0.0 < cell.gripper.state().width < cell.config.gripper_max_width


def _always(cell: FakeCell) -> bool:
    return True


CASES: dict[str, Case] = {
    "move_joint_pose": Case(_q_goal, _arm_moving),
    "move_cartesian_pose": Case(_pose_goal, _arm_moving),
    "ptp_move": Case(_ptp, _arm_moving),
    "play_skill": Case(_dmp, _arm_moving),
    "gripper_open": Case(_gripper_closed, _width_changing, after=3),
    "gripper_close": Case(_gripper_open, _width_changing, after=3),
    # the fake's gripper shows no progress of a fingertip swap (2 s): 0.4 s into it
    "exchange_fingertips": Case(_at_fingertip_station, _always, after=20),
    # latched onto the tool and lifting it out of the rack
    "pick_tool": Case(_args({"tool": "gripper"}),
                      lambda c: c.tool_changer.state().attached == "gripper"
                      and c.arm.state().moving, after=3),
    "place_tool": Case(_place, _arm_moving),
    # latched onto H1 (braked) when the command comes
    "tool_changer": Case(_at_h1_coupling, _always, after=1, instant=True,
                         midway=lambda s: s["tool_changer"]["attached"] == "H1"),
    "screw": Case(_with_screwdriver, lambda c: c.screwdriver.state().running),
    # latched, brakes released, carrying a top plate / pushing the base / turning the table
    "reconfigure_hexapods": Case(
        _plans, lambda c: c.arm.state().moving
        and not all(h.state().brakes_engaged for h in c.hexapods.values()),
        midway=lambda s: not all(h["brakes_engaged"] for h in s["hexapods"].values())),
    "move_rail": Case(_args({"position": 0.5}), lambda c: c.arm.state().moving
                      and not c.rail.state().brakes_engaged,
                      midway=lambda s: s["tool_changer"]["attached"] == "rail_anchor"),
    "turn_table": Case(_table, lambda c: c.arm.state().moving
                       and not c.table.state().plungers_engaged, after=75,
                       midway=lambda s: s["table"]["index"] is None),
    "taught_program": Case(_taught_rail, lambda c: c.arm.state().moving
                           and not c.rail.state().brakes_engaged,
                           midway=lambda s: s["tool_changer"]["attached"] == "rail_anchor"),
    # recovering a gripper left on the flange: moving it back to its slot
    "recover": Case(_place_args_none, lambda c: c.arm.state().moving
                    and c.tool_changer.state().attached == "gripper", after=3),
    "wait": Case(_args({"seconds": 5.0}), _always),
    # an operator who never answers (store operator, nobody sends confirm)
    "confirm": Case(_args({"message": "load the part"}), _always, operator="store",
                    journalled="operator_request"),
    "set_userdata": Case(_args({"values": {"part": "X07"}}), _always, after=1, instant=True),
    "measure": Case(_args({"kpi": "height", "value": 1.0, "lsl": 0.0, "usl": 2.0}), _always,
                    after=1, instant=True, journalled="kpi"),
}


def test_every_state_type_has_a_preempt_case() -> None:
    missing = sorted(set(STATE_TYPES) - set(CASES))
    assert not missing, f"add a preempt/abort case for the new state type(s) {missing}"
    assert not set(CASES) - set(STATE_TYPES)


# -- the run --------------------------------------------------------------------------------
def _behaviour(tmp_path: Path, kind: str, args: dict[str, Any], instant: bool) -> Behaviour:
    outcomes = STATE_TYPES[kind].outcomes()
    nxt = "hold" if instant else "finished"
    transitions = {o: ("failed" if o == "failed" else nxt) for o in outcomes}
    text = ("outcomes: [finished, failed]\nstates:\n"
            f"  s: {{type: {kind}, args: {json.dumps(args)}, "
            f"transitions: {json.dumps(transitions)}}}\n")
    if instant:
        text += ("  hold: {type: wait, args: {seconds: 5.0}, "
                 "transitions: {done: finished, failed: failed}}\n")
    return tree(tmp_path / "behaviours", "b", text)


def _run(tmp_path: Path, kind: str, command: str) -> tuple[FakeCell, SkillStore, RunResult,
                                                             Trigger]:
    case = CASES.get(kind)
    if case is None:
        pytest.fail(f"no preempt/abort case for state type {kind!r}; add one to CASES")
    clock = TriggerClock()
    cell = default_fake_cell(clock)
    store = SkillStore(tmp_path / "store")
    args = case.prepare(cell, store, tmp_path)
    b = _behaviour(tmp_path, kind, args, case.instant)
    cell.drain_events()
    trigger = Trigger(cell, store, command, case.when, case.after)
    clock.hook = trigger
    try:
        result = Executor(b, cell=cell, store=store, options=RunOptions(
            autonomy="full", tick=0.02, operator=case.operator, flush_interval=0.05)).run()
    finally:
        clock.hook = None
    return cell, store, result, trigger


def _still(cell: FakeCell) -> dict[str, Any]:
    """What must not change once the run is over (no motion or tool action left running)."""
    s = cell.status()
    return {"q": s["arm"]["q"], "rail": s["rail"]["position"], "table": s["table"]["angle"],
            "tops": {n: h["top_pose"] for n, h in s["hexapods"].items()},
            "width": s["gripper"]["width"], "tips": s["gripper"]["fingertips"],
            "screw": s["screwdriver"]["angle"], "changer": s["tool_changer"]}


def assert_cell_safe(cell: FakeCell, kind: str) -> None:
    """Brakes, plungers, arm, tools and the tool changer after a preempt or abort."""
    s = cell.status()
    for name, h in s["hexapods"].items():
        assert h["brakes_engaged"], f"{kind}: hexapod {name} brakes left released"
    assert s["rail"]["brakes_engaged"], f"{kind}: rail brakes left released"
    tc = s["tool_changer"]
    if s["table"]["index"] is not None:
        assert s["table"]["plungers_engaged"], f"{kind}: table plungers left retracted at an index"
    else:
        # Stopped between two indices: the plungers cannot engage off an index angle (the fake
        # refuses, like the real table). The table is not free: the arm holds it through the
        # latched handle, and the tool changer refuses to unlatch a released table.
        assert kind == "turn_table", f"{kind}: the table left between indices"
        assert not s["table"]["plungers_engaged"]
        assert (tc["locked"], tc["attached"]) == (True, "table_handle"), \
            f"{kind}: the table is between indices and nothing holds it"
    assert not s["arm"]["moving"], f"{kind}: the arm still moves"
    assert s["arm"]["protective_stop"] == "", \
        f"{kind}: protective stop after the stop: {s['arm']['protective_stop']}"
    assert not s["screwdriver"]["running"], f"{kind}: the screwdriver still runs"
    assert s["stuck"] == [], f"{kind}: brakes stuck: {s['stuck']}"
    # the tool changer: open and empty, or latched onto something that cannot fall or move
    if not tc["locked"]:
        assert tc["attached"] == "", f"{kind}: open tool changer reports {tc['attached']}"
    else:
        name = tc["attached"]
        assert name, f"{kind}: tool changer locked onto nothing"
        part_kind = {c.name: c.kind for c in cell.components()}[name]
        if part_kind == "hexapod":
            assert s["hexapods"][name]["brakes_engaged"]
        elif part_kind == "rail_anchor":
            assert s["rail"]["brakes_engaged"]
        elif part_kind == "table_handle":
            assert s["table"]["plungers_engaged"] or s["table"]["index"] is None
        else:
            assert part_kind in ("tool", "fixture", "trolley"), part_kind
    if s["table"]["index"] is not None:
        assert unsafe_reasons(cell) == []
    else:
        assert unsafe_reasons(cell) == ["table plungers retracted"]
    before = _still(cell)
    cell.clock.sleep(SETTLE)
    assert _still(cell) == before, f"{kind}: something still moved after the run ended"


def assert_journalled(store: SkillStore, result: RunResult, command: str, kind: str,
                      instant: bool) -> None:
    status = "aborted" if command == "abort" else "preempted"
    where = "hold" if instant else "s"
    assert (result.status, result.last_state) == (status, where), result
    assert f"{command} by the operator in state {where!r}" in result.error
    entries = read_journal(store.db, result.run)
    end = entries[-1]
    assert (end["kind"], end["status"], end["last_state"]) == ("run_ended", status, where)
    ops = [e for e in entries if e["kind"] == "operator"]
    assert [(e["action"], e["ok"]) for e in ops] == [(command, True)]
    entered = [e["state"] for e in entries if e["kind"] == "state_entered"]
    assert entered == (["s", "hold"] if instant else ["s"])
    if instant:
        hops = [(e["state"], e["to"]) for e in entries if e["kind"] == "transition"]
        assert hops == [("s", "hold")], f"{kind} did not finish before the command"
    else:
        assert not [e for e in entries if e["kind"] == "transition"]
    assert not [e for e in entries if e["kind"] == "state_failed"], kind
    events = [e.get("event") for e in entries if e["kind"] == "device_event"]
    if command == "abort":
        assert "safe_stop" in events
    assert "protective_stop" not in events
    (summary,) = [r for r in list_runs(store.db) if r.run == result.run]
    assert (summary.status, summary.last_state) == (status, where)


@pytest.mark.parametrize("command", ["preempt", "abort"])
@pytest.mark.parametrize("kind", sorted(STATE_TYPES))
def test_preempt_and_abort_leave_the_cell_safe(tmp_path: Path, kind: str, command: str) -> None:
    cell, store, result, trigger = _run(tmp_path, kind, command)
    case = CASES[kind]
    assert trigger.snapshot is not None, f"{kind}: the state never got to the middle of its work"
    assert case.midway(trigger.snapshot), f"{kind}: not mid-work when the command was sent"
    assert_journalled(store, result, command, kind, case.instant)
    if case.journalled:
        assert case.journalled in [e["kind"] for e in read_journal(store.db, result.run)]
    assert_cell_safe(cell, kind)
