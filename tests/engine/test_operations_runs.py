"""The runs use case (:mod:`engine.operations.runs`, ``runs_launch``, ``runs_supervise``):
running in this process on the fake cell, launching real detached ``cell run`` processes on
real TinyDB files, and supervising a run from another process."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from engine.behaviours import control
from engine.behaviours.journal import RunSummary, find_run, list_runs
from engine.errors import BadInput, CellBusy, NotFound
from engine.fake import default_fake_cell
from engine.operations import runs_launch
from engine.operations.runs import CellSource, RunRequest, pairs_from_items, run_here
from engine.operations.runs_launch import (
    LaunchRequest,
    LaunchStatus,
    launch,
    launch_status,
    recent_launches,
    status_from_launch,
)
from engine.operations.runs_supervise import NOT_YET_HANDLED, supervise
from engine.ports import Cell
from engine.provenance import current_host
from engine.store import Database, SkillStore
from engine.workspace import Workspace

CELL = Path(sys.executable).with_name("cell")
#: ``cell run`` on the fake cell, as a console's launcher would start it.
RUN_FAKE = [str(CELL), "run", "--cell", "fake"]

GOOD = """\
parameters:
  secs: {type: number, default: 0.2}
outcomes: [finished, failed]
states:
  settle:
    type: wait
    args: {seconds: $param.secs}
    transitions: {done: finished, failed: failed}
"""
GATED = """\
outcomes: [finished, failed]
states:
  hold:
    type: wait
    args: {seconds: 0.0}
    transitions: {done: finished, failed: failed}
    autonomy: {done: full}
"""


@pytest.fixture
def ws(tmp_path: Path) -> Workspace:
    workspace = Workspace(tmp_path / "home")
    workspace.behaviours_dir.mkdir(parents=True)
    (workspace.behaviours_dir / "good.yaml").write_text(GOOD)
    (workspace.behaviours_dir / "gated.yaml").write_text(GATED)
    return workspace


@pytest.fixture
def store(ws: Workspace) -> SkillStore:
    return SkillStore(ws.store_dir)


class _Cells:
    """A CellSource over the fake cell that remembers what happened to its cells."""

    def __init__(self) -> None:
        self.opened = 0
        self.kept: list[Cell] = []
        self.closed: list[Cell] = []

    def open(self) -> Cell:
        self.opened += 1
        return default_fake_cell()

    def source(self) -> CellSource:
        return CellSource(open=self.open, keep=self.kept.append, close=self.closed.append)


def _until(what: str, condition: Any, timeout: float = 30.0) -> Any:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = condition()
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


def _settled(store: SkillStore, launch_id: str, timeout: float = 30.0) -> LaunchStatus:
    """The launch once it is no longer ``starting`` (nor its run ``running``)."""
    return _until(f"launch {launch_id} to settle", lambda: (
        lambda s: s if s.status not in ("starting", "running") else None)(
        launch_status(store, launch_id)), timeout)


def _dead(pid: int, timeout: float = 10.0) -> None:
    """Wait until ``pid`` runs no more (a zombie nobody reaped yet counts as dead)."""
    stat = Path(f"/proc/{pid}/stat")

    def dead() -> bool:
        try:
            return stat.read_text().rpartition(")")[2].split()[0] in ("Z", "X")
        except (FileNotFoundError, ProcessLookupError):
            return True
    _until(f"pid {pid} to die", dead, timeout)


@pytest.fixture
def holder(ws: Workspace, store: SkillStore) -> Iterator[dict[str, Any]]:
    """A real run in another process that holds the fake cell, waiting for the operator."""
    proc = subprocess.Popen([*RUN_FAKE, "gated", "--autonomy", "low", "--operator", "store",
                             "--home", str(ws.root)], stdin=subprocess.DEVNULL,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        live = _until("the holder's operator request", lambda: next(
            (d for d in control.live_status(store.db) if d.get("requests")), None))
        yield {"proc": proc, "run": live["run"]}
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.communicate(timeout=30)


# -- run in this process ---------------------------------------------------------------------
def test_run_here_finishes_reports_progress_and_keeps_then_closes_the_cell(
        ws: Workspace, store: SkillStore) -> None:
    cells = _Cells()
    entries: list[dict[str, Any]] = []
    notes: list[str] = []
    report = run_here(RunRequest("good", params={"secs": "0.1"}, repeat=2), store=store,
                      behaviours=ws.behaviours_dir, cells=cells.source(),
                      listener=entries.append, note=notes.append)
    assert report.ok and report.failure == ""
    assert [r.status for r in report.results] == ["finished", "finished"]
    doc = report.to_dict()
    assert doc["ok"] and len(doc["runs"]) == 2 and doc["run"] == report.results[1].run
    assert [e["kind"] for e in entries].count("run_started") == 2
    assert notes[0] == "-- run 1/2" and notes[1] == f"run {report.results[0].run}: finished " \
        "(finished)"
    assert cells.opened == 1 and len(cells.kept) == 1 and cells.closed == cells.kept
    summary = find_run(store.db, report.last.run)
    assert summary is not None and summary.data["params"] == {"secs": 0.1}


def test_run_here_stops_at_the_first_run_that_does_not_succeed(
        ws: Workspace, store: SkillStore) -> None:
    cells = _Cells()
    report = run_here(RunRequest("gated", autonomy="low", repeat=3), store=store,
                      behaviours=ws.behaviours_dir, cells=cells.source())
    assert not report.ok and len(report.results) == 1
    assert report.last.status == "failed" and "--autonomy full" in report.failure
    assert report.failure.startswith(f"run {report.last.run} failed")


def test_run_here_refuses_before_opening_the_cell(ws: Workspace, store: SkillStore) -> None:
    cells = _Cells()
    with pytest.raises(BadInput, match="expected a number"):
        run_here(RunRequest("good", params={"secs": "fast"}), store=store,
                 behaviours=ws.behaviours_dir, cells=cells.source())
    with pytest.raises(BadInput, match="has no parameter 'speed'"):
        run_here(RunRequest("good", params={"speed": "1"}), store=store,
                 behaviours=ws.behaviours_dir, cells=cells.source())
    with pytest.raises(BadInput, match="no behaviour named 'nothing'"):
        run_here(RunRequest("nothing"), store=store, behaviours=ws.behaviours_dir,
                 cells=cells.source())
    with pytest.raises(BadInput, match="autonomy level 'max'"):
        run_here(RunRequest("good", autonomy="max"), store=store,
                 behaviours=ws.behaviours_dir, cells=cells.source())
    with pytest.raises(BadInput, match="repeat must be >= 1"):
        run_here(RunRequest("good", repeat=0), store=store, behaviours=ws.behaviours_dir,
                 cells=cells.source())
    assert cells.opened == 0 and list_runs(store.db) == []


def test_run_here_refused_by_a_busy_cell_closes_it_and_keeps_nothing(
        ws: Workspace, store: SkillStore, holder: dict[str, Any]) -> None:
    cells = _Cells()
    with pytest.raises(CellBusy, match=f"cell busy: run {holder['run']} by user"):
        run_here(RunRequest("good"), store=store, behaviours=ws.behaviours_dir,
                 cells=cells.source())
    assert cells.opened == 1 and cells.kept == [] and len(cells.closed) == 1


def test_pairs_from_items() -> None:
    assert pairs_from_items(["a=1", " b =x=y", "c="], "--param") == [
        ("a", "1"), ("b", "x=y"), ("c", "")]
    with pytest.raises(BadInput, match="--param 'oops': expected KEY=VALUE"):
        pairs_from_items(["oops"], "--param")
    with pytest.raises(BadInput, match="expected KEY=VALUE"):
        pairs_from_items(["=1"], "--param")


# -- launch detached -------------------------------------------------------------------------
def test_a_launch_that_runs_reports_its_run_and_ends_finished(
        ws: Workspace, store: SkillStore) -> None:
    first = launch(store, ws, LaunchRequest("good", {"secs": "0.3"}, "full"), command=RUN_FAKE,
                   user="ada")
    assert first.status in ("starting", "running", "finished") and first.pid is not None
    assert first.user == "ada" and first.params == {"secs": "0.3"} and first.autonomy == "full"
    assert Path(first.log).parent == ws.root / "run-logs"
    done = _settled(store, first.launch)
    assert done.status == "finished" and done.outcome == "finished" and done.reason == ""
    summary = find_run(store.db, done.run)
    assert summary is not None and summary.status == "finished"
    assert summary.data["params"] == {"secs": 0.3} and summary.data["autonomy"] == "full"
    assert [s.launch for s in recent_launches(store)] == [first.launch]


def test_a_launch_refused_because_another_run_holds_the_cell_says_so(
        ws: Workspace, store: SkillStore, holder: dict[str, Any]) -> None:
    started = launch(store, ws, LaunchRequest("good"), command=RUN_FAKE)
    refused = _settled(store, started.launch)
    assert refused.status == "refused" and refused.run == "" and refused.ended_at_start
    assert refused.reason.startswith(f"cell busy: run {holder['run']} by user ")
    assert "\n" not in refused.reason
    # the holder is untouched, and supervision reaches it from this process
    reply = supervise(store, "abort", user="ada")
    assert reply.handled and reply.run == holder["run"]
    _, err = holder["proc"].communicate(timeout=30)
    assert holder["proc"].returncode == 1 and "aborted" in err
    assert launch_status(store, started.launch).status == "refused"


def test_a_launch_with_a_bad_parameter_or_behaviour_shows_the_reason(
        ws: Workspace, store: SkillStore) -> None:
    (ws.behaviours_dir / "broken.yaml").write_text(GOOD.replace("done: finished",
                                                                "done: finnished"))
    bad = launch(store, ws, LaunchRequest("good", {"secs": "fast"}), command=RUN_FAKE)
    unknown = launch(store, ws, LaunchRequest("nothing"), command=RUN_FAKE)
    broken = launch(store, ws, LaunchRequest("broken"), command=RUN_FAKE)
    assert _settled(store, bad.launch).reason == "--param secs=fast: expected a number"
    assert "no behaviour named 'nothing'; fix: use one of ['broken', 'gated', 'good']" in \
        _settled(store, unknown.launch).reason
    broken_status = _settled(store, broken.launch)
    assert broken_status.status == "refused" and "'finnished'" in broken_status.reason
    assert [s.launch for s in recent_launches(store)] == [broken.launch, unknown.launch,
                                                          bad.launch]
    assert list_runs(store.db) == []


def test_a_launch_killed_before_it_reports_is_reported_as_died(
        ws: Workspace, store: SkillStore) -> None:
    started = launch(store, ws, LaunchRequest("good"), command=RUN_FAKE)
    assert started.pid is not None
    # the store's lock held here: the launched process cannot report anything until killed
    with Database(ws.store_dir).transaction():
        os.killpg(started.pid, signal.SIGKILL)
        _dead(started.pid)
    died = _until("the exit code", lambda: (lambda s: s if "SIGKILL" in s.reason else None)(
        launch_status(store, started.launch)), timeout=15)
    assert died.status == "died" and died.run == "" and died.ended_at_start
    assert died.reason.startswith(f"the run process (pid {started.pid}) was killed by "
                                  "SIGKILL before it reported")


def test_a_launch_that_dies_quotes_the_last_line_of_its_log(
        ws: Workspace, store: SkillStore) -> None:
    started = launch(store, ws, LaunchRequest("good"), command=[str(CELL), "run", "--cell",
                                                                "nonsense"])
    died = _settled(store, started.launch)
    assert died.status == "died"
    assert "exited with code 2 before it reported; last line of good-" in died.reason
    assert "Invalid value for '--cell'" in died.reason


def test_a_launch_that_cannot_start_its_process(ws: Workspace, store: SkillStore) -> None:
    status = launch(store, ws, LaunchRequest("good"), command=[str(ws.root / "no-such-cell")])
    assert status.status == "died" and status.pid is None
    assert status.reason.startswith("could not start the run process")


def test_launch_validates_its_request_before_recording_anything(
        ws: Workspace, store: SkillStore) -> None:
    with pytest.raises(BadInput, match="autonomy level 'max'"):
        launch(store, ws, LaunchRequest("good", autonomy="max"), command=RUN_FAKE)
    with pytest.raises(BadInput, match="expected a behaviour name"):
        launch(store, ws, LaunchRequest(" "), command=RUN_FAKE)
    with pytest.raises(BadInput, match="expected the command"):
        launch(store, ws, LaunchRequest("good"), command=[])
    assert recent_launches(store) == []
    with pytest.raises(NotFound, match="no launch 'L0'"):
        launch_status(store, "L0")
    with pytest.raises(NotFound, match="no launch 'L0'"):
        runs_launch.report_started(store, "L0", "R1")


def test_only_the_last_launches_are_kept(ws: Workspace, store: SkillStore,
                                         monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(runs_launch, "MAX_LAUNCHES", 3)
    ids = [launch(store, ws, LaunchRequest("good"), command=[str(ws.root / "nothing")]).launch
           for _ in range(5)]
    assert [s.launch for s in recent_launches(store)] == ids[:1:-1]
    assert [s.launch for s in recent_launches(store, limit=2)] == ids[:2:-1]
    assert recent_launches(store, user="nobody-else") == []


def _doc(**fields: Any) -> dict[str, Any]:
    return {"launch": "L1", "behaviour": "good", "params": {}, "autonomy": "high",
            "user": "ada", "host": current_host(), "created": "2026-01-01T00:00:00.000000Z",
            "pid": 4242, "log": "/w/run-logs/good-L1.log", "refused": "", "runs": [],
            "exit_code": None, "spawn_error": "", **fields}


def _summary(status: str) -> RunSummary:
    return RunSummary(run="R1", behaviour="good", cell="fake", user="ada", started="",
                      ended="", status=status, outcome="", last_state="settle", error="",
                      data={})


def test_status_from_launch_covers_every_case() -> None:
    assert status_from_launch(_doc(), None, True, "").status == "starting"
    assert status_from_launch(_doc(pid=None), None, None, "").status == "starting"
    refused = status_from_launch(_doc(refused="cell busy: run R0"), None, False, "x")
    assert (refused.status, refused.reason) == ("refused", "cell busy: run R0")
    died = status_from_launch(_doc(exit_code=1), None, False, "Traceback: boom")
    assert died.status == "died" and died.reason == (
        "the run process (pid 4242) exited with code 1 before it reported; last line of "
        "good-L1.log: Traceback: boom")
    gone = status_from_launch(_doc(), None, False, "")
    assert gone.reason == ("the run process (pid 4242) ended before it reported; its log "
                           "good-L1.log is empty")
    running = status_from_launch(_doc(runs=["R1"]), _summary("running"), True, "")
    assert (running.status, running.run, running.last_state) == ("running", "R1", "settle")
    cut = status_from_launch(_doc(runs=["R1"], exit_code=-9), _summary("running"), False, "")
    assert cut.status == "interrupted" and cut.reason == (
        "the run process (pid 4242) was killed by SIGKILL while the run was going on")
    ended = status_from_launch(_doc(runs=["R1"]), _summary("aborted"), False, "")
    assert ended.status == "aborted" and ended.started


def test_one_line_keeps_the_first_line_and_counts_the_rest() -> None:
    assert runs_launch.one_line("a\nb\n\nc\n") == "a (and 2 more line(s))"
    assert runs_launch.one_line("  just this  ") == "just this"


# -- supervise -------------------------------------------------------------------------------
def test_supervise_answers_refuses_and_says_when_nothing_runs(
        ws: Workspace, store: SkillStore, holder: dict[str, Any]) -> None:
    with pytest.raises(BadInput, match="force: state 'hold' has no outcome 'bogus'; its "
                                       r"outcomes are \['done', 'failed'\]"):
        supervise(store, "force", "bogus")
    with pytest.raises(BadInput, match="unknown command 'jump'"):
        supervise(store, "jump")
    with pytest.raises(NotFound, match="run 'R0' is not running"):
        supervise(store, "pause", run="R0")
    reply = supervise(store, "confirm", run=holder["run"], user="ada")
    assert reply.handled and reply.result == "answered q1"
    assert reply.to_dict() == {"run": holder["run"], "command": "confirm", "arg": "",
                               "result": "answered q1"}
    out, _ = holder["proc"].communicate(timeout=30)
    assert holder["proc"].returncode == 0
    assert find_run(store.db, holder["run"]) is not None
    with pytest.raises(NotFound, match="no run is active"):
        supervise(store, "pause")


def test_supervise_returns_without_an_answer_after_the_wait(
        ws: Workspace, store: SkillStore) -> None:
    # a run holding the lock whose executor does not poll (this process took the lock)
    control.acquire(store.db, "cell", "R-quiet", "good", {}, lease=60.0)
    try:
        reply = supervise(store, "pause", wait=0.1)
        assert not reply.handled and reply.result == NOT_YET_HANDLED and reply.run == "R-quiet"
    finally:
        control.release(store.db, "cell", "R-quiet", {"status": "aborted"})
