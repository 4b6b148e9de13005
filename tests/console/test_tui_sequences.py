"""Pilot tests of the Sequences screen: validation status, a detached run on the fake cell,
pausing and resuming it, answering its operator confirmation, attaching from a new console."""

from __future__ import annotations

import os
import signal
from pathlib import Path
from typing import Any

from _tui_helpers import fake_app, run, settle, until

from console.tui.app import CellConsole
from console.tui.screens.dialogs import ConfirmDialog, PromptDialog
from console.tui.screens.sequences import SequencesScreen
from console.tui.widgets.state_graph import StateGraph
from engine.behaviours import control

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


def _app(tmp_path: Path) -> CellConsole:
    app = fake_app(tmp_path, cell_factory=None, extras={"run_cell": "fake"})
    beh = app.ctx.workspace.behaviours_dir
    beh.mkdir(parents=True, exist_ok=True)
    (beh / "ask.yaml").write_text(ASK)
    (beh / "broken.yaml").write_text(BROKEN)
    return app


def _stop(screens: list[Any]) -> None:
    """End a run a test started (the run is detached: it would outlive the test)."""
    proc = screens[0].launched if screens else None
    if proc is not None and proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(10)
        except Exception:  # noqa: BLE001 - last resort for a hung run
            os.killpg(proc.pid, signal.SIGKILL)


def test_run_pause_confirm_and_finish(tmp_path: Path) -> None:
    app = _app(tmp_path)
    db = app.ctx.store.db
    screens: list[Any] = []

    async def go() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            await until(pilot, lambda: app.control_known, what="control")
            await pilot.press("f3")
            await until(pilot, lambda: isinstance(app.screen, SequencesScreen)
                        and len(app.screen.trees) == 2, what="the behaviours")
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
        _stop(screens)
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
        _stop(screens)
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
            await settle(pilot)

    try:
        run(attach())
    finally:
        _stop(screens)
