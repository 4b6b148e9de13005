"""The executor against the real fake cell and a real store: autonomy, pause/resume, preempt,
abort, force, start-at, retry limits, errors, journal, run lock, re-teaching."""

from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from _behaviour_states import kinds, registry, tree

from engine.behaviours import control
from engine.behaviours.executor import COMMAND_HANDLERS, Executor, RunOptions, RunResult
from engine.behaviours.graph import mermaid
from engine.behaviours.journal import list_runs, read_journal, show_run
from engine.behaviours.schema import Behaviour, BehaviourError
from engine.behaviours.state import Context, State
from engine.clock import ManualClock
from engine.errors import BadInput, CellBusy
from engine.fake import FakeCell, default_fake_cell
from engine.store import Skill, SkillStore

HEAD = "userdata:\n  choice: 'yes'\n  n: 0\noutcomes: [finished, failed]\nstates:\n"


@pytest.fixture
def store(tmp_path: Path) -> SkillStore:
    return SkillStore(tmp_path / "store")


@pytest.fixture
def cell() -> FakeCell:
    return default_fake_cell()


def _run(b: Behaviour, cell: FakeCell, store: SkillStore, **options: Any) -> RunResult:
    return Executor(b, cell=cell, store=store, registry=registry(store.db),
                    options=RunOptions(**options)).run()


def _b(tmp_path: Path, states: str, **subs: str) -> Behaviour:
    return tree(tmp_path / "behaviours", "b", HEAD + states, **subs)


def _journal(store: SkillStore, result: RunResult) -> list[dict[str, Any]]:
    return read_journal(store.db, result.run)


def test_runs_to_finished_and_journals_every_transition(tmp_path: Path, cell: FakeCell,
                                                        store: SkillStore) -> None:
    b = _b(tmp_path, "  a: {type: step, args: {ticks: 3}, transitions: {done: b, failed: "
           "failed}}\n  b: {type: choose, args: {pick: $userdata.choice}, transitions: "
           "{yes: finished, no: failed, failed: failed}}\n")
    r = _run(b, cell, store)
    assert (r.status, r.outcome, r.ok, r.transitions) == ("finished", "finished", True, 2)
    entries = _journal(store, r)
    ks = kinds(entries)
    assert ks[0] == "run_started" and ks[-1] == "run_ended"
    hops = [(e["state"], e["outcome"], e["to"]) for e in entries if e["kind"] == "transition"]
    assert hops == [("a", "done", "b"), ("b", "yes", "finished")]
    assert entries[0]["autonomy"] == "high"
    summary, _ = show_run(store.db, r.run[:-2])
    assert summary.status == "finished" and summary.last_state == "b"


def test_sub_behaviour_runs_with_its_arguments(tmp_path: Path, cell: FakeCell,
                                               store: SkillStore) -> None:
    sub = "parameters:\n  t: {type: number}\noutcomes: [ok, bad]\nstates:\n  x: {type: step," \
          " args: {ticks: $param.t}, transitions: {done: ok, failed: bad}}\n"
    b = _b(tmp_path, "  a: {type: behaviour, behaviour: sub, args: {t: 4}, transitions: "
           "{ok: finished, bad: failed}}\n", sub=sub)
    r = _run(b, cell, store)
    assert r.status == "finished" and r.last_state == "a.x"
    hops = [(e["state"], e["outcome"], e["to"]) for e in _journal(store, r)
            if e["kind"] == "transition"]
    assert hops == [("a.x", "done", "a.ok"), ("a", "ok", "finished")]
    assert "state \"a (sub)\" as a {" in mermaid(b)


# -- autonomy ------------------------------------------------------------------------------

GATED = "  a:\n    type: step\n    transitions: {done: finished, failed: failed}\n" \
        "    autonomy: {done: full}\n"


def test_outcome_above_the_granted_autonomy_fails_at_once_without_operator(
        tmp_path: Path, cell: FakeCell, store: SkillStore) -> None:
    t0 = time.monotonic()
    r = _run(_b(tmp_path, GATED), cell, store, autonomy="high")
    assert time.monotonic() - t0 < 2.0
    assert r.status == "failed" and "--autonomy full" in r.error
    assert _run(_b(tmp_path, GATED), cell, store, autonomy="full").ok


def _answer_when_asked(store: SkillStore, cell: FakeCell, command: str, arg: str = "") -> None:
    def worker() -> None:
        for _ in range(500):
            for live in control.live_status(store.db, cell.name):
                if live.get("requests"):
                    control.send_command(store.db, cell.name, str(live["run"]), command, arg)
                    return
            time.sleep(0.01)

    threading.Thread(target=worker, daemon=True).start()


@pytest.mark.parametrize(("command", "arg", "status"), [("confirm", "", "finished"),
                                                        ("autonomy", "full", "finished"),
                                                        ("decline", "", "preempted")])
def test_gated_outcome_waits_for_the_operator_through_the_store(
        tmp_path: Path, cell: FakeCell, store: SkillStore, command: str, arg: str,
        status: str) -> None:
    _answer_when_asked(store, cell, command, arg)
    r = _run(_b(tmp_path, GATED), cell, store, autonomy="low", operator="store",
             flush_interval=0.02)
    assert r.status == status
    ops = [e for e in _journal(store, r) if e["kind"] == "operator"]
    assert ops and ops[0]["action"] == command and ops[0]["user"]


def test_operator_state_without_terminal_fails_with_how_to_grant(
        tmp_path: Path, cell: FakeCell, store: SkillStore) -> None:
    b = _b(tmp_path, "  a: {type: ask, args: {message: load the part}, transitions: "
           "{confirmed: finished, rejected: failed, failed: failed}}\n")
    r = _run(b, cell, store)
    assert r.status == "finished" and r.outcome == "failed" and not r.ok
    failed = [e for e in _journal(store, r) if e["kind"] == "state_failed"]
    assert "no terminal" in failed[0]["error"] and "--autonomy" in failed[0]["error"]


# -- supervision ---------------------------------------------------------------------------

def test_pause_holds_before_the_next_state_until_resume(tmp_path: Path, cell: FakeCell,
                                                        store: SkillStore) -> None:
    b = _b(tmp_path, "  a: {type: send, args: {command: pause, ticks: 2}, transitions: "
           "{done: b, failed: failed}}\n  b: {type: step, transitions: {done: finished, "
           "failed: failed}}\n")

    def resume() -> None:
        for _ in range(500):
            live = control.live_status(store.db, cell.name)
            if live and live[0].get("paused") and live[0].get("state") == "b":
                control.send_command(store.db, cell.name, str(live[0]["run"]), "resume")
                return
            time.sleep(0.01)

    threading.Thread(target=resume, daemon=True).start()
    r = _run(b, cell, store, flush_interval=0.02)
    assert r.ok
    entries = _journal(store, r)
    order = [(e["kind"], e.get("action") or e.get("state")) for e in entries
             if e["kind"] in ("operator", "state_entered")]
    assert order == [("state_entered", "a"), ("operator", "pause"), ("operator", "resume"),
                     ("state_entered", "b")]


def _brakes_and_changer(cell: FakeCell) -> tuple[bool, bool, str]:
    tc = cell.tool_changer.state()
    return cell.hexapods["H1"].state().brakes_engaged, tc.locked, tc.attached


@pytest.mark.parametrize(("command", "careless"), [("preempt", False), ("preempt", True),
                                                   ("abort", True)])
def test_preempt_and_abort_stop_motion_and_leave_the_cell_safe(
        tmp_path: Path, store: SkillStore, command: str, careless: bool) -> None:
    # wall time passes alongside cell time, so the push (10 s of cell time) is still running
    # when the command arrives: 0.5 ms of wall time per 10 ms tick
    cell = default_fake_cell(PacedClock())
    flag = str(careless).lower()
    b = _b(tmp_path, f"  move:\n    type: reconfigure\n    args: {{careless: {flag}}}\n"
           "    transitions: {done: finished, failed: failed}\n")

    def stop_midway() -> None:
        for _ in range(1000):
            live = control.live_status(store.db, cell.name)
            if live and not cell.hexapods["H1"].state().brakes_engaged:
                control.send_command(store.db, cell.name, str(live[0]["run"]), command)
                return
            time.sleep(0.005)

    threading.Thread(target=stop_midway, daemon=True).start()
    r = _run(b, cell, store, flush_interval=0.02)
    assert r.status == ("aborted" if command == "abort" else "preempted")
    assert _brakes_and_changer(cell) == (True, True, "H1")
    assert not cell.arm.state().moving
    entries = _journal(store, r)
    if careless or command == "abort":
        events = [e.get("event") for e in entries if e["kind"] == "device_event"]
        assert "safe_stop" in events


class PacedClock(ManualClock):
    """A manual clock with wall time passing alongside cell time (like hardware)."""

    def sleep(self, seconds: float) -> None:
        time.sleep(0.0005)
        super().sleep(seconds)


def test_every_supervision_command_has_a_handler() -> None:
    assert set(COMMAND_HANDLERS) == set(control.COMMANDS)


def test_of_two_flow_commands_the_first_counts_and_the_state_is_never_entered(
        tmp_path: Path, cell: FakeCell, store: SkillStore) -> None:
    b = _b(tmp_path, "  a: {type: step, transitions: {done: finished, failed: failed}}\n")
    for command in ("autonomy", "preempt", "abort", "resume"):
        control.send_command(store.db, cell.name, "", command, "full" * (command == "autonomy"))
    r = _run(b, cell, store)
    assert (r.status, r.last_state) == ("preempted", "a")
    assert r.error == "preempt by the operator in state 'a'"
    entries = _journal(store, r)
    ops = [(e["action"], e["ok"], e["result"]) for e in entries if e["kind"] == "operator"]
    assert ops == [("autonomy", True, "done"), ("preempt", True, "done"),
                   ("abort", False, "ignored: preempt came first"),
                   ("resume", False, "ignored: preempt came first")]
    assert not [e for e in entries if e["kind"] in ("state_entered", "transition")]
    assert control.pending_commands(store.db, cell.name, r.run) == []  # all answered


class _BreaksTheCommandFile(State):
    """Starts a 10 s arm motion, then damages the cell's command file (restored on exit, so
    the run can still end cleanly); never finishes by itself."""

    def on_enter(self, ctx: Context) -> None:
        q0 = ctx.cell.arm.state().q
        t = np.linspace(0.0, 10.0, 11)
        ctx.cell.arm.follow_joint_trajectory(t, q0 + 0.05 * t[:, None])
        self.path = Path(ctx.params["store"]) / f"{control.commands_file(ctx.cell.name)}.json"
        self.text = self.path.read_text()
        self.path.write_text("{not json")

    def update(self, ctx: Context) -> str | None:
        return None

    def on_exit(self, ctx: Context) -> None:
        self.path.write_text(self.text)


def test_unreadable_commands_fail_the_run_and_stop_the_cell_as_an_abort(
        tmp_path: Path, cell: FakeCell, store: SkillStore) -> None:
    control.send_command(store.db, cell.name, "other-run", "pause")  # the file exists
    b = tree(tmp_path / "behaviours", "b", "parameters:\n  store: {type: text}\n"
             "outcomes: [finished, failed]\nstates:\n  a: {type: breaks, transitions: "
             "{done: finished, failed: failed}}\n")
    r = Executor(b, cell=cell, store=store, registry={"breaks": _BreaksTheCommandFile},
                 options=RunOptions(params={"store": str(store.db.root)})).run()
    assert r.status == "failed" and "cannot read supervision commands" in r.error
    assert not cell.arm.state().moving
    events = [e.get("event") for e in _journal(store, r) if e["kind"] == "device_event"]
    assert "safe_stop" in events


def test_force_takes_an_outcome_of_the_active_state(tmp_path: Path, cell: FakeCell,
                                                    store: SkillStore) -> None:
    b = _b(tmp_path, "  a: {type: send, args: {command: force, arg: failed}, transitions: "
           "{done: finished, failed: b}}\n  b: {type: step, transitions: {done: finished, "
           "failed: failed}}\n")
    r = _run(b, cell, store)
    assert r.ok
    tr = [e for e in _journal(store, r) if e["kind"] == "transition"]
    assert (tr[0]["state"], tr[0]["outcome"], tr[0]["forced"]) == ("a", "failed", True)
    bad = _b(tmp_path, "  a: {type: send, args: {command: force, arg: nope, ticks: 3}, "
             "transitions: {done: finished, failed: failed}}\n")
    r2 = _run(bad, cell, store)
    op = [e for e in _journal(store, r2) if e["kind"] == "operator"][0]
    assert r2.ok and not op["ok"] and "has no outcome 'nope'" in op["result"]


def test_start_at_a_state_with_userdata(tmp_path: Path, cell: FakeCell,
                                        store: SkillStore) -> None:
    b = _b(tmp_path, "  a: {type: fault, transitions: {done: b, failed: failed}}\n"
           "  b: {type: choose, args: {pick: $userdata.choice}, transitions: {yes: finished, "
           "no: c, failed: failed}}\n  c: {type: step, transitions: {done: finished, failed: "
           "failed}}\n")
    assert _run(b, cell, store).outcome == "failed"  # the fault in a
    r = _run(b, cell, store, start_at="b", userdata={"choice": "no"})
    assert r.ok
    entries = _journal(store, r)
    assert [e["state"] for e in entries if e["kind"] == "state_entered"] == ["b", "c"]
    assert entries[0]["start_at"] == "b" and entries[0]["userdata"] == {"choice": "no"}
    with pytest.raises(BadInput, match="--start-at 'zz'"):
        _run(b, cell, store, start_at="zz")


def test_retry_limit_ends_the_run(tmp_path: Path, cell: FakeCell, store: SkillStore) -> None:
    b = _b(tmp_path, "  a: {type: step, retry_limit: 2, transitions: {done: b, failed: "
           "failed}}\n  b: {type: choose, transitions: {yes: a, no: finished, failed: "
           "failed}}\n")
    r = _run(b, cell, store)
    assert r.status == "failed" and "entered 4 times; its retry_limit is 2" in r.error


def test_device_error_is_the_failed_outcome_and_a_bug_aborts_safely(
        tmp_path: Path, cell: FakeCell, store: SkillStore) -> None:
    r = _run(_b(tmp_path, "  a: {type: fault, transitions: {done: finished, failed: "
                "failed}}\n"), cell, store)
    assert (r.status, r.outcome) == ("finished", "failed")
    failed = [e for e in _journal(store, r) if e["kind"] == "state_failed"][0]
    assert failed["device"] == "gripper" and "slipped" in failed["error"]
    r = _run(_b(tmp_path, "  a: {type: boom, transitions: {done: finished, failed: "
                "failed}}\n"), cell, store)
    assert r.status == "failed" and "bug in state 'a'" in r.error and "boom" in r.error
    events = [e.get("event") for e in _journal(store, r) if e["kind"] == "device_event"]
    assert "safe_stop" in events


def test_invalid_behaviour_cannot_start(tmp_path: Path, cell: FakeCell,
                                        store: SkillStore) -> None:
    b = _b(tmp_path, "  a: {type: move_to_skill, args: {skill: nowhere}, transitions: "
           "{done: finished, failed: failed}}\n")
    with pytest.raises(BehaviourError, match="no skill named 'nowhere'"):
        _run(b, cell, store)
    assert list_runs(store.db) == []


# -- lock, journal, re-teaching ------------------------------------------------------------

def test_second_run_on_a_busy_cell_is_refused_and_a_stale_lock_is_taken_over(
        store: SkillStore) -> None:
    db = store.db
    control.acquire(db, "c1", "R1", "b", {}, lease=30.0)
    with pytest.raises(CellBusy, match=r"cell busy: run R1 by user \S+ since \d{4}-"):
        control.acquire(db, "c1", "R2", "b", {}, lease=30.0)
    with pytest.raises(CellBusy, match="one run at a time per workspace"):
        control.acquire(db, "c2", "R3", "b", {}, lease=30.0)  # the fake beside the sim cell
    control.release(db, "c1", "R1", {"status": "finished"})
    control.acquire(db, "c9", "R8", "b", {}, lease=0.01)
    time.sleep(0.05)
    assert {r.run: r.status for r in list_runs(db)}["R8"] == "interrupted"
    control.acquire(db, "c9", "R9", "b", {}, lease=30.0)
    runs = {r.run: r for r in list_runs(db)}
    assert runs["R8"].status == "interrupted" and runs["R9"].status == "running"


def test_reteaching_a_skill_changes_the_next_run(tmp_path: Path, cell: FakeCell,
                                                 store: SkillStore) -> None:
    q0 = cell.arm.state().q
    store.put(Skill(name="place", kind="joint_pose", payload={"q": (q0 + 0.2).tolist()}))
    b = _b(tmp_path, "  a: {type: move_to_skill, args: {skill: place}, transitions: "
           "{done: finished, failed: failed}}\n")
    text = b.path.read_text()
    r1 = _run(b, cell, store)
    np.testing.assert_allclose(cell.arm.state().q, q0 + 0.2, atol=1e-6)
    store.put(Skill(name="place", kind="joint_pose", payload={"q": (q0 - 0.1).tolist()}),
              expected_version=1)
    r2 = _run(b, cell, store)
    np.testing.assert_allclose(cell.arm.state().q, q0 - 0.1, atol=1e-6)
    assert b.path.read_text() == text
    used = [[(e["name"], e["version"]) for e in _journal(store, r) if e["kind"] == "skill_used"]
            for r in (r1, r2)]
    assert used == [[("place", 1)], [("place", 2)]]
