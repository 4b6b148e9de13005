"""The Sequences screen follows the store within 200 ms (issue 13): the state machine shows the
active state of a run started elsewhere (``cell run`` in another process) as it goes; a launch
refused because another run holds the cell shows with its reason as soon as the refusal is in
the store; a run dialog text that cannot even be launched says why in the panel."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from _screen_text import screen_text
from _tui_helpers import fake_app, run, until
from test_tui_follows_changes import check_latencies
from textual.widgets import Input, Static

from console.tui.app import CellConsole
from console.tui.screens.dialogs import ConfirmDialog, PromptDialog
from console.tui.screens.sequences import SequencesScreen
from engine.operations.runs_launch import launch_status
from engine.operations.runs_supervise import is_active, live_runs, supervise
from engine.store import SkillStore

STEPS = """\
outcomes: [finished, failed]
states:
  first:
    type: confirm
    args: {message: "First step done?"}
    transitions: {confirmed: second, rejected: failed, failed: failed}
  second:
    type: confirm
    args: {message: "Second step done?"}
    transitions: {confirmed: finished, rejected: failed, failed: failed}
"""
ASK = """\
outcomes: [finished, failed]
states:
  ask:
    type: confirm
    args: {message: "Is the part in place?"}
    transitions: {confirmed: finished, rejected: failed, failed: failed}
"""
CELL = Path(sys.executable).with_name("cell")


def _app(tmp_path: Path) -> CellConsole:
    app = fake_app(tmp_path, cell_factory=None, extras={"run_cell": "fake"})
    beh = app.ctx.workspace.behaviours_dir
    beh.mkdir(parents=True, exist_ok=True)
    (beh / "steps.yaml").write_text(STEPS)
    (beh / "ask.yaml").write_text(ASK)
    return app


def _run_elsewhere(app: CellConsole, name: str) -> subprocess.Popen[str]:
    return subprocess.Popen([str(CELL), "run", name, "--cell", "fake", "--operator", "store",
                             "--home", str(app.ctx.workspace.root)], stdin=subprocess.DEVNULL,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def _end(proc: subprocess.Popen[str]) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
    proc.communicate(timeout=30)


class StoreClock:
    """When a condition on the store first held, looked at by the test whenever the store's
    change stamp moved (a read of a few bytes every call)."""

    def __init__(self, store: SkillStore) -> None:
        self.store = store
        self.stamp = -1

    def moved(self) -> bool:
        stamp = self.store.db.change_stamp()
        if stamp == self.stamp:
            return False
        self.stamp = stamp
        return True


async def _sequences(pilot: Any) -> SequencesScreen:
    app = pilot.app
    await until(pilot, lambda: app.control_known, what="control")
    await pilot.press("f3")
    await until(pilot, lambda: isinstance(app.screen, SequencesScreen)
                and len(app.screen.trees) == 2, timeout=20.0, what="the behaviours")
    screen = app.screen
    assert isinstance(screen, SequencesScreen)
    return screen


def _active(app: CellConsole, state: str) -> bool:
    return any(line.lstrip("│ ").startswith(f"▶ {state} ") for line in
               screen_text(app).splitlines() for line in [line.split("│")[-2]
                                                          if line.count("│") >= 2 else line])


def test_the_state_machine_shows_the_active_state_of_a_run_started_elsewhere(
        tmp_path: Path) -> None:
    """A run of two confirmation states started by ``cell run``; each is answered from
    elsewhere (through the store, as another console or ``cell runs confirm`` would)."""
    app = _app(tmp_path)
    store = app.ctx.store
    proc: subprocess.Popen[str] | None = None

    async def go() -> None:
        nonlocal proc
        async with app.run_test(size=(80, 24)) as pilot:
            await _sequences(pilot)
            proc = _run_elsewhere(app, "steps")
            clock = StoreClock(store)
            latencies: dict[str, float] = {}
            entered: dict[str, float] = {}
            answered: set[str] = set()
            end = time.monotonic() + 40
            while len(latencies) < 2:
                if time.monotonic() > end:
                    if proc.poll() is None:
                        os.killpg(proc.pid, signal.SIGTERM)
                    out, err = proc.communicate(timeout=30)
                    raise AssertionError((entered, latencies, out, err, screen_text(app)))
                if isinstance(app.screen, ConfirmDialog):
                    app.pop_screen()                # this console's copy of the question
                live: dict[str, Any] = {}
                if clock.moved():
                    docs = [d for d in live_runs(store) if is_active(d)]
                    live = docs[0] if docs else {}
                    state = str(live.get("state", ""))
                    if state and state not in entered:
                        entered[state] = time.monotonic()
                for state, at in entered.items():
                    if state not in latencies and _active(app, state):
                        latencies[state] = time.monotonic() - at
                for rid in (live.get("requests") or {}):
                    if live.get("state") in latencies and rid not in answered:
                        answered.add(rid)           # answered elsewhere, once it was seen
                        supervise(store, "confirm", str(rid), user="elsewhere", wait=0.0)
                await pilot.pause(0.005)
            assert set(latencies) == {"first", "second"}
            check_latencies(list(latencies.values()))

    try:
        run(go())
    finally:
        if proc is not None:
            _end(proc)


def test_a_refused_launch_shows_its_reason_as_soon_as_it_is_in_the_store(
        tmp_path: Path) -> None:
    app = _app(tmp_path)
    store = app.ctx.store
    holder = _run_elsewhere(app, "ask")            # holds the cell, waiting for an answer
    screen_: list[SequencesScreen] = []

    async def go() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            screen = await _sequences(pilot)
            screen_.append(screen)
            await until(pilot, lambda: isinstance(app.screen, ConfirmDialog), timeout=30,
                        what="the other run's question")
            app.pop_screen()                        # answer it later
            await pilot.press("down")              # steps (ask, steps)
            await pilot.press("s")
            await until(pilot, lambda: isinstance(app.screen, PromptDialog))
            await pilot.press("enter")
            clock = StoreClock(store)
            refused_at = 0.0
            end = time.monotonic() + 30
            while not refused_at:
                assert time.monotonic() < end, "no refusal in the store"
                if clock.moved() and screen.launched and \
                        launch_status(store, screen.launched[0]).status == "refused":
                    refused_at = time.monotonic()
                await pilot.pause(0.005)
            while "steps refused" not in screen_text(app):
                assert time.monotonic() < refused_at + 5, screen_text(app)
                await pilot.pause(0.01)
            latency = time.monotonic() - refused_at
            text = screen_text(app)
            assert "cell busy: run" in text, text
            check_latencies([latency])

    try:
        run(go())
    finally:
        _end(holder)
        for screen in screen_:
            for launch_id in screen.launched:
                pid = launch_status(store, launch_id).pid
                if pid is not None:
                    with contextlib.suppress(ProcessLookupError):
                        os.killpg(pid, signal.SIGTERM)


def test_a_run_dialog_text_that_cannot_be_launched_says_why_in_the_panel(
        tmp_path: Path) -> None:
    app = _app(tmp_path)

    async def go() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            screen = await _sequences(pilot)
            await pilot.press("s")
            await until(pilot, lambda: isinstance(app.screen, PromptDialog))
            app.screen.query_one(Input).value = "autonomy=high secs='fast"
            await pilot.press("enter")
            await until(pilot, lambda: "not started" in str(
                screen.query_one("#run-status", Static).content), what="the reason")
            status = str(screen.query_one("#run-status", Static).content)
            assert status.startswith("ask not started: run dialog:"), status
            assert "quote values with spaces" in status
            assert any("ask not started" in line
                       for line in screen.query_one("#journal").lines_written)
            assert screen.launched == []            # nothing was launched

    run(go())


GRIP = """\
outcomes: [finished, failed]
states:
  open:
    type: gripper_open
    transitions: {done: finished, failed: failed}
"""


def test_a_run_that_fails_early_shows_why_in_the_panel(tmp_path: Path) -> None:
    app = _app(tmp_path)
    (app.ctx.workspace.behaviours_dir / "grip.yaml").write_text(GRIP)
    screens: list[SequencesScreen] = []

    async def go() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            await until(pilot, lambda: app.control_known, what="control")
            await pilot.press("f3")
            await until(pilot, lambda: isinstance(app.screen, SequencesScreen)
                        and len(app.screen.trees) == 3, timeout=20.0, what="the behaviours")
            screen = app.screen
            assert isinstance(screen, SequencesScreen)
            screens.append(screen)
            await pilot.press("down", "s")          # ask, grip, steps
            await until(pilot, lambda: isinstance(app.screen, PromptDialog))
            await pilot.press("enter")
            try:
                await until(pilot, lambda: "why: open: gripper: cannot open" in str(
                    screen.query_one("#run-status", Static).content), timeout=30,
                    what="the reason of the failure")
            except AssertionError as exc:
                raise AssertionError(f"{exc}:\n{screen_text(app)}") from None
            status = str(screen.query_one("#run-status", Static).content)
            assert "status: finished (failed)" in status, status
            assert any("open failed: gripper: cannot open" in line
                       for line in screen.query_one("#journal").lines_written)
            text = screen_text(app)
            assert "why: open: gripper: cannot" in text, text

    try:
        run(go())
    finally:
        for screen in screens:
            for launch_id in screen.launched:
                pid = launch_status(app.ctx.store, launch_id).pid
                if pid is not None:
                    with contextlib.suppress(ProcessLookupError):
                        os.killpg(pid, signal.SIGTERM)
