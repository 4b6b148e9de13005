"""Recovery on the fake cell: each state an interruption can leave, surveyed, then recovered
through the ports (the interlocks hold), ending in the safe state; and as a run."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from engine import programs
from engine.behaviours import control
from engine.behaviours.journal import list_runs, read_journal
from engine.errors import CellBusy, DeviceError, InterlockError
from engine.fake import FakeCell, default_fake_cell
from engine.operations.recover import recover_here, survey_cell
from engine.operations.runs import CellSource
from engine.programs.moves import find_component, follow_poses, sample_times
from engine.programs.passive import rotated_about
from engine.store import SkillStore


def _safe(cell: FakeCell) -> None:
    assert programs.survey(cell) == [], [f.line() for f in programs.survey(cell)]
    tc = cell.tool_changer.state()
    assert not tc.attached and not tc.locked
    assert cell.rail.state().brakes_engaged and cell.table.state().plungers_engaged
    assert cell.table.state().index is not None
    assert all(h.state().brakes_engaged for h in cell.hexapods.values())
    layouts = cell.layout_poses()
    assert any(all(np.linalg.norm(cell.hexapods[n].state().top_pose[:3] - p[:3]) < 2e-3
                   for n, p in poses.items()) for poses in layouts.values())
    assert all(t["docked"] for t in cell.status()["tools"].values())


def _steps(cell: FakeCell) -> list[str]:
    return [f.step for f in programs.survey(cell)]


def _latched_on(cell: FakeCell, name: str) -> None:
    programs.approach(cell, find_component(cell, kind="hexapod", name=name).coupling, 0.08,
                      f"to {name}")
    programs.latch(cell, name)


def test_a_safe_cell_is_left_alone() -> None:
    cell = default_fake_cell()
    assert survey_cell(cell).safe and "nothing to do" in survey_cell(cell).lines()[0]
    t0, q0 = cell.clock.now(), cell.arm.state().q.copy()
    report = programs.recover(cell)
    assert report.ok and report.steps == []
    assert cell.clock.now() == t0 and np.array_equal(cell.arm.state().q, q0)


def test_a_plate_left_between_layouts_is_braked_unlatched_and_carried_back() -> None:
    cell = default_fake_cell()
    _latched_on(cell, "H1")
    cell.hexapods["H1"].release_brakes()
    pose = cell.arm.state().tool_pose
    t = sample_times(2.0)
    poses = np.repeat(pose[None], t.size, axis=0)
    poses[:, 2] += np.linspace(0.0, 0.006, t.size)               # 6 mm up: between layouts
    follow_poses(cell, t, poses, "carry H1 part-way")
    found = survey_cell(cell)
    assert [f.step for f in found.findings] == ["passive", "plates"]
    assert "latched onto H1" in found.lines()[0] and "engage H1's brakes" in found.lines()[0]
    assert "not at a pose of the layout" in found.lines()[1]
    seen: list[str] = []
    report = programs.recover(cell, on_finding=lambda f: seen.append(f.step))
    assert report.ok and seen == ["passive", "plates"]
    _safe(cell)


def test_a_tool_on_the_flange_goes_back_to_its_slot() -> None:
    cell = default_fake_cell()
    programs.pick_tool(cell, "gripper")
    assert _steps(cell) == ["tool"]
    assert programs.recover(cell).ok
    _safe(cell)


def test_the_table_between_indices_is_turned_to_the_nearest_one() -> None:
    cell = default_fake_cell()
    handle = find_component(cell, kind="table_handle")
    programs.approach(cell, handle.coupling, 0.08, "to the handle")
    programs.latch(cell, handle.name)
    cell.table.retract_plungers()
    st = cell.status()["table"]
    t = sample_times(1.0)
    s = np.linspace(0.0, 1.0, t.size)
    poses = rotated_about(cell.arm.state().tool_pose, np.asarray(st["centre"]),
                          np.asarray(st["axis"]), 0.2 * s)
    follow_poses(cell, t, poses, "turn part-way")
    assert cell.table.state().index is None
    with pytest.raises(InterlockError):             # the interlocks hold: no unlatch like this
        cell.tool_changer.unlock()
    assert _steps(cell) == ["passive"]
    assert "at the nearest index" in programs.survey(cell)[0].action
    assert programs.recover(cell).ok
    _safe(cell)
    assert cell.table.state().angle == pytest.approx(0.0, abs=1e-3)     # back, not on


def test_a_protective_stop_and_a_failing_brake_need_a_second_recovery() -> None:
    cell = default_fake_cell()
    _latched_on(cell, "H2")
    cell.hexapods["H2"].release_brakes()
    cell.inject_fault("brake_fails", "H2")
    with pytest.raises(DeviceError):
        programs.recover(cell)
    assert "passive" in _steps(cell)                  # still latched, nothing fell
    assert cell.tool_changer.state().attached == "H2"
    assert programs.recover(cell).ok                 # the fault was a one-off: again
    _safe(cell)


def test_recovery_is_a_journalled_run_and_waits_for_a_live_run(tmp_path: Path) -> None:
    cell = default_fake_cell()
    store = SkillStore(tmp_path / "store")
    programs.pick_tool(cell, "screwdriver")
    control.acquire(store.db, cell.name, "R-live", "headlight_x07", {}, 60.0)
    with pytest.raises(CellBusy, match="cell busy: run R-live"):
        recover_here(store=store, cells=CellSource(open=lambda: cell))
    assert cell.tool_changer.state().attached == "screwdriver"       # nothing moved
    control.release(store.db, cell.name, "R-live", {"status": "finished"})
    report = recover_here(store=store, cells=CellSource(open=lambda: cell))
    assert report.ok
    _safe(cell)
    run = list_runs(store.db)[-1]
    assert (run.behaviour, run.status, run.outcome) == ("recover", "finished", "finished")
    programs_done = [e for e in read_journal(store.db, run.run) if e["kind"] == "program"]
    steps = [s["name"] for s in programs_done[0]["report"]["steps"]]
    assert steps and "screwdriver is on the flange" in steps[0]


def test_a_killed_runs_lock_does_not_block_recovery(tmp_path: Path) -> None:
    cell = default_fake_cell()
    store = SkillStore(tmp_path / "store")
    programs.pick_tool(cell, "gripper")
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()                                     # a run process that is gone
    control.acquire(store.db, cell.name, "R-dead", "headlight_x07", {}, 60.0)
    with store.db.transaction() as tx:
        assert control.update_live(tx, cell.name, "R-dead", {"pid": child.pid})
    assert control.live_status(store.db, cell.name)[0]["stale"]       # heartbeat is fresh
    assert recover_here(store=store, cells=CellSource(open=lambda: cell)).ok
    _safe(cell)
    runs = {r.run: r.status for r in list_runs(store.db)}
    assert runs["R-dead"] == "interrupted"
