"""Reconfiguration programs, tool exchange, calibration by guidance, status and events."""

from __future__ import annotations

import json

import numpy as np
import pytest

from engine.errors import InterlockError
from engine.events import DeviceEvent
from engine.ports import Cell
from engine.programs import (
    calibrate_component,
    move_rail,
    pick_tool,
    place_tool,
    reconfigure_hexapods,
    turn_table,
)
from engine.programs.moves import pose_distance

from .helpers import assert_safe, guide_to, hold_pose_path, latch_onto


def test_status_is_json_with_the_contract_keys(cell: Cell) -> None:
    s = json.loads(json.dumps(cell.status()))
    assert len(s["rail"]["range"]) == 2 and len(s["rail"]["axis"]) == 3
    assert s["table"]["index_angles"] and len(s["table"]["centre"]) == 3
    assert set(s["hexapods"]) == set(cell.hexapods)
    for tool in ("gripper", "screwdriver"):
        assert s["tools"][tool]["docked"] is True and s["tools"][tool]["slot"]


def test_components_are_discoverable_by_kind(cell: Cell) -> None:
    kinds = [c.kind for c in cell.components()]
    assert kinds.count("rail_anchor") == 1 and kinds.count("table_handle") == 1
    hexapods = {c.name for c in cell.components() if c.kind == "hexapod"}
    assert hexapods == set(cell.hexapods)
    tools = {c.name for c in cell.components() if c.kind == "tool"}
    assert {"gripper", "screwdriver"} <= tools
    assert "rack_slot" in kinds
    for c in cell.components():
        assert c.coupling.shape == (7,)
        assert abs(np.linalg.norm(c.coupling[3:]) - 1.0) < 1e-6


def test_move_rail_ends_at_its_target(cell: Cell) -> None:
    lo, hi = cell.status()["rail"]["range"]
    start = cell.rail.state().position
    target = start + 0.1 if start + 0.1 <= hi else start - 0.1
    report = move_rail(cell, target)
    assert report.ok
    assert abs(cell.rail.state().position - target) <= 1e-3
    assert report.check("rail position error").ok
    assert [s.name for s in report.steps][1:] == [
        "approach anchor", "latch", "release brakes", "push base", "engage brakes", "unlatch",
        "withdraw"]
    assert cell.tool_changer.state().attached == ""
    assert_safe(cell)


def test_turn_table_ends_at_the_index(cell: Cell) -> None:
    st = cell.table.state()
    n = len(cell.status()["table"]["index_angles"])
    assert st.index is not None
    target = st.index + 1 if st.index + 1 < n else st.index - 1
    report = turn_table(cell, target)
    assert report.ok
    final = cell.table.state()
    assert final.index == target and final.plungers_engaged
    assert report.check("table angle error").ok
    assert_safe(cell)


def test_reconfigure_hexapods_ends_at_the_planned_poses(cell: Cell) -> None:
    plan = {}
    for name, h in cell.hexapods.items():
        top = h.state().top_pose
        goal = top.copy()
        goal[:3] += [0.01, -0.01, 0.01]
        plan[name] = hold_pose_path(top, goal, 2.0)
    report = reconfigure_hexapods(cell, plan)
    assert report.ok
    for name, (_, poses) in plan.items():
        d, a = pose_distance(cell.hexapods[name].state().top_pose, poses[-1])
        assert d <= 2e-3 and a <= 0.01
        assert report.check(f"{name}: min leg margin").margin >= 0.0
    assert_safe(cell)


def test_pick_and_place_a_tool(cell: Cell) -> None:
    pick_tool(cell, "gripper")
    assert cell.tool_changer.state().attached == "gripper"
    with pytest.raises(InterlockError, match="holds"):
        move_rail(cell, cell.rail.state().position + 0.05)   # precondition: changer free
    place_tool(cell, "gripper")
    assert cell.tool_changer.state().attached == ""
    assert cell.status()["tools"]["gripper"]["docked"] is True


def test_calibration_by_guidance_stores_the_frame(cell: Cell) -> None:
    target = next(c for c in cell.components() if c.kind in ("trolley", "fixture", "hexapod"))
    wrong = target.coupling.copy()
    wrong[:3] += 0.02
    cell.frames.set(target.name, wrong)
    guide_to(cell, target.coupling)
    report = calibrate_component(cell, target.name)
    assert report.ok
    assert pose_distance(cell.frames.get(target.name), target.coupling)[0] < 1e-3
    cell.arm.set_gravity_compensation(False)


def test_safe_stop_engages_what_it_can_and_never_raises(cell: Cell) -> None:
    latch_onto(cell, "rail_anchor")
    cell.rail.release_brakes()
    cell.safe_stop()
    cell.safe_stop()
    assert_safe(cell)


def test_events_are_drained_once(cell: Cell) -> None:
    cell.drain_events()
    with pytest.raises(InterlockError):
        cell.rail.release_brakes()
    latch_onto(cell, "rail_anchor")
    events = cell.drain_events()
    assert events and all(isinstance(e, DeviceEvent) for e in events)
    json.dumps([e.to_dict() for e in events])
    assert any(e.level in ("warning", "error") for e in events)     # the refusal
    assert cell.drain_events() == []
