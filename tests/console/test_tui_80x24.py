"""An operator finds everything at 80x24: the screens' tabs and the active one on the top line,
the take-control key never cut off, keys by name in the footer and the palette, preempt and
abort asking first (on keys nothing else uses), the run dialog remembering the last choices
(also after a restart), and a too-short recording refused before any overwrite question."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path
from typing import Any

from _screen_text import screen_text
from _tui_helpers import fake_app, ready, run, settle, until
from textual.binding import Binding
from textual.widgets import Input, Label

from console.tui.app import SCREENS, CellConsole
from console.tui.screens.dialogs import (
    ConfirmDialog,
    PromptDialog,
    SaveCaptureDialog,
    StopRunDialog,
)
from console.tui.screens.sequences import SequencesScreen
from console.tui.widgets.capture_buffer import CaptureBuffer
from console.tui.widgets.screen_tabs import ScreenTabs, tabs_text
from engine.operations.runs_launch import launch_status
from engine.store import Skill

ASK = """\
parameters:
  secs: {type: number, default: 0.2}
outcomes: [finished, failed]
states:
  ask:
    type: confirm
    args: {message: "Is the part in place?"}
    transitions: {confirmed: settle, rejected: failed, failed: failed}
  settle:
    type: wait
    args: {seconds: $param.secs}
    transitions: {done: finished, failed: failed}
"""


def _top(app: CellConsole) -> str:
    return screen_text(app).splitlines()[0]


def test_every_screen_shows_the_tabs_and_which_is_active(tmp_path: Path) -> None:
    app = fake_app(tmp_path, cell_label="fake cell")

    async def go() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            await ready(pilot)
            for i, mode in enumerate(SCREENS):
                await pilot.press(f"f{i + 1}")
                await until(pilot, lambda m=mode: app.current_mode == m)  # type: ignore[misc]
                await pilot.pause(0.1)
                top = _top(app)
                for j, name in enumerate(SCREENS.values()):
                    assert f"F{j + 1} {name}" in top, top
                assert app.screen.query_one(ScreenTabs).active == mode
                assert "fake cell · in control" in top, top
                footer = screen_text(app).splitlines()[-1]
                assert "full_stop" not in footer and "^q Quit" in footer, footer
            # a click on a tab switches too
            await pilot.click(ScreenTabs, offset=(3, 0))
            await until(pilot, lambda: app.current_mode == "teach", what="Teach by a click")

    run(go())
    text, columns = tabs_text("jobs", ("simulated cell · watching · ctrl+t take · anna@pc "
                                       "controls", "watching · ctrl+t take"), 80)
    active = next(s for s in text.spans if "reverse" in str(s.style))
    assert text.plain[active.start:active.end] == " F4 Jobs " and len(text.plain) == 80
    assert columns[active.start] == "jobs" and text.plain.rstrip().endswith("ctrl+t take")
    text, _ = tabs_text("teach", ("x" * 200,), 80)                  # cut at its end
    assert len(text.plain) == 80 and text.plain.rstrip().endswith("x…")


def test_keys_are_named_in_the_footer_and_the_palette(tmp_path: Path) -> None:
    app = fake_app(tmp_path)

    async def go() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            await ready(pilot)
            footer = screen_text(app).splitlines()[-1]
            for hint in ("1 Grav", "a Mark", "r Rec", "^s Save", "x Discard", "^q Quit"):
                assert hint in footer, footer
            helps = {c.title: c.help for c in app.get_system_commands(app.screen)}
            assert helps["Teach: Next axis"].endswith("key .")
            assert helps["Teach: Larger step"].endswith("key +")
            assert helps["Teach: Save"].endswith("key ctrl+s")
            assert helps["Go to Teach"].endswith("key F1")
            assert not any(word in h for h in helps.values()
                           for word in ("full_stop", "comma", "equals_sign", "key minus"))
            await pilot.press("f3")
            await until(pilot, lambda: isinstance(app.screen, SequencesScreen))
            helps = {c.title: c.help for c in app.get_system_commands(app.screen)}
            assert "asks first" in helps["Sequences: Preempt"]
            assert helps["Sequences: Abort"].endswith("key ctrl+k")

    run(go())
    # every key a screen shows has a description
    for screen_type in CellConsole.MODES.values():
        for b in screen_type.BINDINGS:                        # type: ignore[union-attr]
            assert isinstance(b, Binding) and b.description, (screen_type, b)
    keys = {b.key: t for t in CellConsole.MODES.values()
            for b in t.BINDINGS if isinstance(b, Binding)}  # type: ignore[union-attr]
    assert keys["x"].__name__ == "TeachScreen"               # x is discard, and only that
    assert sum(b.key == "x" for t in CellConsole.MODES.values()
               for b in t.BINDINGS if isinstance(b, Binding)) == 1  # type: ignore[union-attr]


def test_the_take_control_key_stays_on_the_top_line_when_another_console_takes_over(
        tmp_path: Path) -> None:
    first = fake_app(tmp_path, user="anna")
    second = fake_app(tmp_path, user="bob_with_a_rather_long_user_name")
    second.ctx.store = first.ctx.store

    async def go() -> None:
        async with first.run_test(size=(80, 24)) as p1:
            await ready(p1)
            await until(p1, lambda: first.lease.held(), what="first in control")
            assert "anna · in control" in _top(first)
            async with second.run_test(size=(80, 24)) as p2:
                second.lease.db = first.ctx.store.db
                second.acquire_control()
                await ready(p2)
                await until(p2, lambda: not second.in_control, what="second watching")
                await p2.pause(0.1)
                assert "watching · ctrl+t take" in _top(second), _top(second)
                await p2.press("ctrl+t")
                await until(p2, lambda: isinstance(second.screen, ConfirmDialog))
                await p2.press("y")
                await until(p2, lambda: second.in_control, what="second took control")
                # the first console learns it from the store and says how to take it back
                await until(p1, lambda: "watching · ctrl+t take" in _top(first), timeout=20,
                            what="the first console watching")
                assert "F5 Cell" in _top(first) and len(_top(first)) <= 80

    run(go())


def _sequences_app(tmp_path: Path) -> CellConsole:
    app = fake_app(tmp_path, cell_factory=None, extras={"run_cell": "fake"})
    beh = app.ctx.workspace.behaviours_dir
    beh.mkdir(parents=True, exist_ok=True)
    (beh / "timed.yaml").write_text(ASK)
    return app


def _stop_launched(app: CellConsole, screens: list[Any]) -> None:
    """End the detached runs a test launched."""
    for screen in screens:
        for launch_id in screen.launched:
            pid = launch_status(app.ctx.store, launch_id).pid
            if pid is None:
                continue
            try:
                os.killpg(pid, signal.SIGTERM)
            except ProcessLookupError:
                continue
            end = time.monotonic() + 10
            while time.monotonic() < end:
                try:
                    os.kill(pid, 0)
                except ProcessLookupError:
                    break
                time.sleep(0.05)


def _dialog_text(app: CellConsole) -> str:
    """The labels of the dialog shown (title, body, keys) as one line."""
    return " ".join(" ".join(str(label.content).split()) for label in app.screen.query(Label))


async def _open_run_dialog(pilot: Any) -> str:
    app = pilot.app
    await pilot.press("s")
    await until(pilot, lambda: isinstance(app.screen, PromptDialog), what="the run dialog")
    return str(app.screen.query_one(Input).value)


def test_preempt_asks_what_the_stop_does_and_the_run_dialog_remembers(tmp_path: Path) -> None:
    app = _sequences_app(tmp_path)
    screens: list[Any] = []

    async def go() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            await until(pilot, lambda: app.control_known, what="control")
            await pilot.press("f3")
            await until(pilot, lambda: isinstance(app.screen, SequencesScreen)
                        and "timed" in app.screen.trees, timeout=20.0, what="the behaviours")
            screen: Any = app.screen
            screens.append(screen)
            assert await _open_run_dialog(pilot) == "autonomy=high secs=0.2"
            app.screen.query_one(Input).value = "autonomy=full secs=60"
            await pilot.press("enter")
            await until(pilot, lambda: screen.live is not None
                        and screen.live.get("status") == "running", timeout=30,
                        what="the run")
            await until(pilot, lambda: isinstance(app.screen, ConfirmDialog), timeout=20,
                        what="the run's question")
            app.pop_screen()                           # answer it later
            await pilot.press("x")                     # x preempts nothing here
            await pilot.pause(0.5)
            assert not isinstance(app.screen, ConfirmDialog)
            await pilot.press("k")
            await until(pilot, lambda: isinstance(app.screen, StopRunDialog))
            shown = _dialog_text(app)
            assert "Preempt timed" in shown and "state ask" in shown, shown
            assert "clean-up" in shown and "ends preempted" in shown, shown
            assert "y preempt · n keep running" in shown, shown
            await pilot.press("n")                     # keep it running
            await pilot.pause(0.5)
            assert screen.live.get("status") == "running"
            await pilot.press("ctrl+k")
            await until(pilot, lambda: isinstance(app.screen, StopRunDialog))
            shown = _dialog_text(app)
            assert "Abort timed" in shown and "safe stop" in shown and "ends aborted" in shown
            await pilot.press("escape")
            await until(pilot, lambda: not isinstance(app.screen, StopRunDialog))
            await pilot.press("k")
            await until(pilot, lambda: isinstance(app.screen, StopRunDialog))
            await pilot.press("y")
            await until(pilot, lambda: screen.live.get("status") == "preempted", timeout=20,
                        what="the preempted run")
            # the dialog remembers this session's choices
            assert await _open_run_dialog(pilot) == "autonomy=full secs=60"
            await pilot.press("escape")
            await settle(pilot)

    try:
        run(go())
    finally:
        _stop_launched(app, screens)

    # a console opened later (a restart) finds the choices in the workspace's launches
    again = fake_app(tmp_path, cell_factory=None, extras={"run_cell": "fake"})
    again.ctx.store = app.ctx.store

    async def restart() -> None:
        async with again.run_test(size=(80, 24)) as pilot:
            await until(pilot, lambda: again.control_known, what="control")
            await pilot.press("f3")
            await until(pilot, lambda: isinstance(again.screen, SequencesScreen)
                        and "timed" in again.screen.trees, timeout=20.0, what="the behaviours")
            assert await _open_run_dialog(pilot) == "autonomy=full secs=60"
            await pilot.press("escape")
            await settle(pilot)

    run(restart())


def _messages(app: Any) -> list[str]:
    return [n.message for n in app._notifications]


def test_a_too_short_recording_says_so_before_any_overwrite_question(tmp_path: Path) -> None:
    app = fake_app(tmp_path)

    async def go() -> None:
        async with app.run_test(size=(80, 24), notifications=True) as pilot:
            await ready(pilot)
            store = app.ctx.store
            store.put(Skill("reach", "joint_pose", {"q": [0.0] * 7}))   # the name exists
            await pilot.press("1")
            await until(pilot, lambda: app.snapshot.gravity_compensation)
            await pilot.press("r")
            await pilot.pause(0.4)
            await pilot.press("right")                 # one press of guiding
            await pilot.pause(0.8)
            await pilot.press("r")
            await until(pilot, lambda: app.screen.query_one(CaptureBuffer).row_count == 1,
                        what="the recording")
            await pilot.press("ctrl+s")
            await until(pilot, lambda: isinstance(app.screen, SaveCaptureDialog))
            await pilot.press(*"reach", "enter")       # default kind: aldmp
            await until(pilot, lambda: any("not saved" in m for m in _messages(app)),
                        what="the refusal")
            await settle(pilot)
            assert not isinstance(app.screen, ConfirmDialog)   # never asked to overwrite
            refusal = next(m for m in _messages(app) if "not saved" in m)
            assert "too short to save as aldmp" in refusal and "record at least" in refusal, \
                refusal
            assert store.get("reach").version == 1

    run(go())
