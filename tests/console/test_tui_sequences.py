"""Pilot tests of the Sequences screen: validation status, a detached run on the fake cell,
pausing and resuming it, answering its operator confirmation, attaching from a new console,
and launches that are refused or fail at start, shown with their reason."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from _screen_text import screen_text
from _tui_helpers import fake_app, run, settle, until
from textual.widgets import Input, Static

from console.tui.app import CellConsole
from console.tui.screens.dialogs import ConfirmDialog, PromptDialog, StopRunDialog
from console.tui.screens.sequences import SequencesScreen, journal_line
from console.tui.widgets.journal_log import device_text
from console.tui.widgets.launch_list import LaunchList, launch_outcome, launches_text
from console.tui.widgets.state_graph import StateGraph
from engine.behaviours import control
from engine.operations.runs_launch import LaunchStatus, launch_status
from engine.store import SkillStore

ASK = """\
behaviour: ask
description: Ask the operator, then wait.
outcomes: [finished, failed]
states:
  ask:
    type: confirm
    args: {message: "Is the part in place?"}
    transitions: {confirmed: rest, rejected: failed, failed: failed}
  rest:
    type: wait
    args: {seconds: 0.1}
    transitions: {done: finished, failed: failed}
"""
BROKEN = "behaviour: broken\noutcomes: [finished]\nstates:\n  a: {type: wait}\n"
TIMED = """\
parameters:
  secs: {type: number, default: 0.2}
outcomes: [finished, failed]
states:
  settle:
    type: wait
    args: {seconds: $param.secs}
    transitions: {done: finished, failed: failed}
"""
CELL = Path(sys.executable).with_name("cell")


def _app(tmp_path: Path, run_cell: str = "fake", timed: bool = False) -> CellConsole:
    app = fake_app(tmp_path, cell_factory=None, extras={"run_cell": run_cell})
    beh = app.ctx.workspace.behaviours_dir
    beh.mkdir(parents=True, exist_ok=True)
    (beh / "ask.yaml").write_text(ASK)
    (beh / "broken.yaml").write_text(BROKEN)
    if timed:
        (beh / "timed.yaml").write_text(TIMED)
    return app


def _text(screen: Any, widget: str) -> str:
    """Plain text of a Static of the screen."""
    return str(screen.query_one(widget, Static).content)


async def _sequences(pilot: Any, n_behaviours: int) -> Any:
    app = pilot.app
    await until(pilot, lambda: app.control_known, what="control")
    await pilot.press("f3")
    await until(pilot, lambda: isinstance(app.screen, SequencesScreen)
                and len(app.screen.trees) == n_behaviours, timeout=20.0, what="the behaviours")
    return app.screen


async def _start(pilot: Any, text: str | None = None) -> None:
    """``s`` on the selected behaviour, then Enter in the run dialog (with ``text``)."""
    app = pilot.app
    await pilot.press("s")
    await until(pilot, lambda: isinstance(app.screen, PromptDialog), what="the run dialog")
    if text is not None:
        app.screen.query_one(Input).value = text
    await pilot.press("enter")


def _stop(store: SkillStore, screens: list[Any]) -> None:
    """End the runs a test launched (they are detached: they would outlive the test)."""
    for screen in screens:
        for launch_id in screen.launched:
            pid = launch_status(store, launch_id).pid
            if pid is None:
                continue
            try:
                os.killpg(pid, signal.SIGTERM)
            except ProcessLookupError:
                continue
            _wait_gone(pid)


def _wait_gone(pid: int, timeout: float = 10.0) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return
        time.sleep(0.05)
    os.killpg(pid, signal.SIGKILL)


def test_run_pause_confirm_and_finish(tmp_path: Path) -> None:
    app = _app(tmp_path)
    db = app.ctx.store.db
    screens: list[Any] = []

    async def go() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            await until(pilot, lambda: app.control_known, what="control")
            await pilot.press("f3")
            await until(pilot, lambda: isinstance(app.screen, SequencesScreen)
                        and len(app.screen.trees) == 2, timeout=20.0, what="the behaviours")
            screen: Any = app.screen
            screens.append(screen)
            assert screen.trees["ask"] is not None and screen.trees["broken"] is None
            await pilot.press("s")
            await until(pilot, lambda: isinstance(app.screen, PromptDialog))
            await pilot.press("enter")                     # autonomy=high
            # the run asks its question: the console shows it as a prompt
            await until(pilot, lambda: isinstance(app.screen, ConfirmDialog), timeout=20,
                        what="the operator confirmation")
            assert screen.query_one(StateGraph).current == "ask"
            await pilot.press("n")                         # declined
            await until(pilot, lambda: screen.live is not None
                        and screen.live.get("status") != "running", timeout=20,
                        what="the end of the run")
            assert screen.query_one(StateGraph).outcome == "failed"

    try:
        run(go())
    finally:
        _stop(app.ctx.store, screens)
    ended = control.live_status(db)
    assert ended and ended[0]["status"] != "running"


def test_pause_resume_and_attach_from_a_new_console(tmp_path: Path) -> None:
    app = _app(tmp_path)
    screens: list[Any] = []

    async def go() -> int:
        async with app.run_test(size=(80, 24)) as pilot:
            await until(pilot, lambda: app.control_known, what="control")
            await pilot.press("f3")
            await until(pilot, lambda: isinstance(app.screen, SequencesScreen)
                        and len(app.screen.trees) == 2)
            screen: Any = app.screen
            screens.append(screen)
            await pilot.press("s")
            await until(pilot, lambda: isinstance(app.screen, PromptDialog))
            await pilot.press("enter")
            await until(pilot, lambda: isinstance(app.screen, ConfirmDialog), timeout=20)
            app.pop_screen()                               # answer later
            await pilot.press("p")                         # holds before the next state
            await until(pilot, lambda: any("operator pause" in line for line in
                                           screen.query_one("#journal").lines_written),
                        timeout=10, what="the pause in the journal")
            screen._asked.clear()                          # ask again, and confirm
            await until(pilot, lambda: isinstance(app.screen, ConfirmDialog), timeout=10)
            await pilot.press("y")
            await until(pilot, lambda: bool(screen.live and screen.live.get("paused")),
                        timeout=10, what="paused")
            assert screen.live["state"] in ("rest", "ask")
            return int(screen.live["pid"])

    try:
        pid = run(go())
    except BaseException:
        _stop(app.ctx.store, screens)
        raise
    # the console is closed; the run lives on (its own session) and a new console attaches
    os.kill(pid, 0)
    app2 = _app(tmp_path / "again")
    app2.ctx.store = app.ctx.store
    app2.ctx.workspace = app.ctx.workspace

    async def attach() -> None:
        async with app2.run_test(size=(80, 24)) as pilot:
            await until(pilot, lambda: app2.control_known, what="control")
            await pilot.press("f3")
            await until(pilot, lambda: isinstance(app2.screen, SequencesScreen)
                        and app2.screen.run_id != "", timeout=10, what="attached")
            screen: Any = app2.screen
            assert screen.live["paused"] is True
            await pilot.press("c")                         # resume
            await until(pilot, lambda: screen.live.get("status") != "running", timeout=20,
                        what="the end of the run")
            assert screen.query_one(StateGraph).outcome == "finished"
            # the launch made from the first console: its run, finished, in this one's box
            await until(pilot, lambda: bool(screen.launches)
                        and screen.launches[0].status == "finished", timeout=10,
                        what="the launch's outcome")
            assert screen.launches[0].run == screen.run_id
            assert "ask finished" in screen.query_one(LaunchList).text
            await settle(pilot)

    try:
        run(attach())
    finally:
        _stop(app.ctx.store, screens)
    done = launch_status(app.ctx.store, screens[0].launched[0])
    assert (done.status, done.outcome) == ("finished", "finished") and done.run.startswith("R")


def test_a_launch_refused_because_another_run_holds_the_cell_shows_why(
        tmp_path: Path) -> None:
    app = _app(tmp_path)
    root = app.ctx.workspace.root
    holder = subprocess.Popen([str(CELL), "run", "ask", "--cell", "fake", "--operator", "store",
                               "--home", str(root)], stdin=subprocess.DEVNULL,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    screens: list[Any] = []

    async def go() -> str:
        async with app.run_test(size=(80, 24)) as pilot:
            screen = await _sequences(pilot, 2)
            screens.append(screen)
            # the other run asks its question here too; answer it later
            await until(pilot, lambda: isinstance(app.screen, ConfirmDialog), timeout=30,
                        what="the other run's question")
            app.pop_screen()
            held = str(screen.live["run"])
            await _start(pilot)
            await until(pilot, lambda: bool(screen.launches)
                        and screen.launches[0].status == "refused", timeout=30,
                        what="the refusal")
            journal = screen.query_one("#journal").lines_written
            assert any(f"ask refused: cell busy: run {held} by user" in line
                       for line in journal), journal
            shown = screen_text(app)
            assert "ask refused" in shown and "cell busy: run" in shown, shown
            assert screen.run_id == held                   # still following the other run
            await pilot.press("k")                         # preempt it, through the store
            await until(pilot, lambda: isinstance(app.screen, StopRunDialog))
            await pilot.press("y")                         # after saying what it does
            await until(pilot, lambda: screen.live.get("status") == "preempted", timeout=20,
                        what="the preempted run")
            return held

    try:
        held = run(go())
        _, err = holder.communicate(timeout=30)
    finally:
        _stop(app.ctx.store, screens)
        if holder.poll() is None:
            holder.kill()
            holder.communicate(timeout=30)
    assert holder.returncode == 1 and "preempted" in err
    refused = launch_status(app.ctx.store, screens[0].launched[0])
    assert refused.status == "refused" and refused.run == ""
    assert refused.reason.startswith(f"cell busy: run {held} by user ")


def test_a_launch_with_a_bad_parameter_shows_its_reason(tmp_path: Path) -> None:
    app = _app(tmp_path, timed=True)
    screens: list[Any] = []

    async def go() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            screen = await _sequences(pilot, 3)
            screens.append(screen)
            await pilot.press("down", "down")              # ask, broken, timed
            await _start(pilot, "autonomy=high secs=fast")
            await until(pilot, lambda: bool(screen.launches)
                        and screen.launches[0].status == "refused", timeout=30,
                        what="the refusal")
            status = _text(screen, "#run-status")
            assert status == "timed refused: --param secs=fast: expected a number", status
            shown = screen_text(app)
            assert "timed refused" in shown and "--param secs=fast: expected" in shown, shown
            assert any("timed refused: --param secs=fast: expected a number" in line
                       for line in screen.query_one("#journal").lines_written)
            lines = screen_text(app).splitlines()
            assert len(lines) == 24 and max(len(s) for s in lines) <= 80

    try:
        run(go())
    finally:
        _stop(app.ctx.store, screens)
    refused = launch_status(app.ctx.store, screens[0].launched[0])
    assert refused.params == {"secs": "fast"}
    assert refused.reason == "--param secs=fast: expected a number"


def test_a_launch_whose_process_fails_at_start_shows_why(tmp_path: Path) -> None:
    app = _app(tmp_path, run_cell="nonsense")   # a console wired to a cell kind `cell run` lacks
    screens: list[Any] = []

    async def go() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            screen = await _sequences(pilot, 2)
            screens.append(screen)
            await _start(pilot)
            await until(pilot, lambda: bool(screen.launches)
                        and screen.launches[0].status == "died", timeout=30,
                        what="the failure")
            status = _text(screen, "#run-status")
            assert status.startswith("ask failed at start: the run process (pid "), status
            assert "ask failed at start" in screen_text(app)
            assert any("exited with code 2 before it reported" in line and
                       "Invalid value for '--cell'" in line
                       for line in screen.query_one("#journal").lines_written)

    try:
        run(go())
    finally:
        _stop(app.ctx.store, screens)


def _launch(status: str, **fields: Any) -> LaunchStatus:
    return LaunchStatus(launch="L1", behaviour="ask", params={}, autonomy="high", user="ada",
                        host="h", created="2026-01-01T00:00:00.000000Z", pid=1, log="x.log",
                        status=status, **fields)  # type: ignore[arg-type]


def test_launch_outcomes_in_words() -> None:
    assert launch_outcome(_launch("refused", reason="cell busy: run R0")) == \
        "refused: cell busy: run R0"
    assert launch_outcome(_launch("died", reason="the run process (pid 1) ended")) == \
        "failed at start: the run process (pid 1) ended"
    assert launch_outcome(_launch("starting")) == "starting"
    assert launch_outcome(_launch("finished", run="R1", outcome="finished")) == "finished"
    assert launch_outcome(_launch("finished", run="R1", outcome="done")) == "finished (done)"
    text = launches_text([_launch("refused", reason="cell busy"), _launch("starting")])
    assert text.plain.splitlines()[0].endswith("ask refused")
    assert text.plain.splitlines()[1] == "  cell busy"            # the reason, below
    assert text.plain.splitlines()[2].endswith("ask starting")
    assert launches_text([]).plain == "none yet (s starts a run)"


def test_device_events_name_their_device_once() -> None:
    """Regression: the simulated cell's messages name their device ("arm: cartesian motion
    ..."), and the logs used to prefix it again ("arm: arm: ..."); markup in a message is
    shown as text."""
    sim = {"kind": "device_event", "t": 1.0, "device": "arm",
           "message": "arm: cartesian motion of 3.00 s"}
    assert journal_line(sim).count("arm:") == 1
    changer = {"kind": "device_event", "t": 1.0, "device": "tool_changer",
               "message": "tool changer: opened (released gripper)"}
    assert "tool_changer" not in journal_line(changer)
    fake = {"kind": "device_event", "t": 1.0, "device": "rail",
            "message": "Rail brakes released"}
    assert "rail: Rail brakes released" in journal_line(fake)
    assert device_text("arm", "[red]hot") == "arm: \\[red]hot"
