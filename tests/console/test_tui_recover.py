"""The console's Recover (Cell screen, R): it surveys the cell, says what it will do, asks,
and launches the built-in ``recover`` run, whose outcome shows in Sequences."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from _screen_text import screen_text
from _tui_helpers import fake_app, ready, run, settle, until

from console.tui.screens.cell import CellScreen
from console.tui.screens.dialogs import ConfirmDialog
from engine import programs
from engine.operations.runs_launch import recent_launches


def test_recover_says_what_it_will_do_asks_and_launches_the_recover_run(tmp_path: Path) -> None:
    app = fake_app(tmp_path, extras={"run_cell": "fake"})

    async def go() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            await ready(pilot)
            await until(pilot, lambda: app.in_control, what="in control")
            await pilot.press("f5")
            await until(pilot, lambda: isinstance(app.screen, CellScreen), what="Cell screen")
            await pilot.press("R")                          # a safe cell: nothing to do
            await until(pilot, lambda: any("nothing to do" in n.message
                                           for n in app._notifications), what="safe")
            done: list[Any] = []
            app.cell_call(lambda cell: programs.pick_tool(cell, "gripper"),
                          lambda r, e: done.append(e))    # left on the flange, as by a stop
            await until(pilot, lambda: bool(done), what="the tool picked")
            assert done == [None]
            await pilot.press("R")
            await until(pilot, lambda: isinstance(app.screen, ConfirmDialog), what="dialog")
            text = screen_text(app)
            assert "Recover the cell?" in text and "gripper is on the flange" in text
            assert "rack" in text and "The robot moves" in text
            await pilot.press("y")
            await until(pilot, lambda: bool(recent_launches(app.ctx.store)), what="launch")
            await until(pilot, lambda: recent_launches(app.ctx.store)[0].status == "finished",
                        timeout=60, what="the recovery run's outcome")
            status = recent_launches(app.ctx.store)[0]
            assert (status.behaviour, status.outcome) == ("recover", "finished")
            await settle(pilot)

    run(go())
