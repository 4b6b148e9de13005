"""Helpers of the teach-mode pilot tests: enter teach mode for a part, latch onto it, record,
guide with the keys, save, run, and wait for the step the screen shows."""

from __future__ import annotations

from typing import Any

from _tui_helpers import until
from textual.widgets import Input

from console.tui.app import CellConsole
from console.tui.screens.dialogs import PromptDialog, SaveCaptureDialog
from console.tui.screens.teach_program import ChoosePartDialog
from console.tui.widgets.program_teach import ProgramPanel, ProgramView
from engine.ports import Cell
from engine.programs.moves import approach, find_component


def view(app: CellConsole) -> ProgramView | None:
    return app.screen.query_one(ProgramPanel).view


async def step(pilot: Any, key: str, what: str = "") -> None:
    app = pilot.app
    await until(pilot, lambda: (v := view(app)) is not None and v.step == key,
                what=what or f"step {key}")


def onto(kind: str, name: str = "") -> Any:
    """The operator guides the flange onto a part's coupling (done by the cell's own motion)."""
    def go(cell: Cell) -> None:
        cell.tool_changer.set_air(True)
        approach(cell, find_component(cell, kind=kind, name=name).coupling,  # type: ignore[arg-type]
                 0.08, "onto the coupling")

    return go


async def enter(pilot: Any, downs: int) -> None:
    """``p``, then the ``downs + 1``-th part of the list."""
    app = pilot.app
    await pilot.press("p")
    await until(pilot, lambda: isinstance(app.screen, ChoosePartDialog), what="the parts")
    await pilot.press(*["down"] * downs, "enter")
    await until(pilot, lambda: view(app) is not None, what="teach mode")


async def latch_and_record_initial(pilot: Any, kind: str, name: str = "") -> None:
    app = pilot.app
    await step(pilot, "latch")
    fut = app.driver.submit(onto(kind, name))
    await until(pilot, fut.done, timeout=20, what="at the coupling")
    assert fut.exception() is None
    await pilot.press("2")                            # switch 2: lock
    await step(pilot, "record_initial", "latched")
    await pilot.press("b")                            # too early: refused, nothing released
    await pilot.press("a")                            # button A: the initial pose
    await step(pilot, "release", "the initial pose recorded")


async def guide(pilot: Any, keys: list[str]) -> None:
    for key in keys:
        await pilot.press(key)
        await pilot.pause(0.25)                       # one jog is spread over 5 ticks


async def save(pilot: Any, name: str | None) -> None:
    """``s``; type ``name`` (None: keep the name offered) and Enter."""
    app = pilot.app
    await pilot.press("s")
    await until(pilot, lambda: isinstance(app.screen, SaveCaptureDialog), what="the name")
    if name is not None:
        app.screen.query_one("#name", Input).value = name
    await pilot.press("enter")


async def run_program(pilot: Any) -> None:
    app = pilot.app
    await pilot.press("e")
    await until(pilot, lambda: isinstance(app.screen, PromptDialog), what="the run dialog")
    await pilot.press("enter")                        # the name saved last is offered
    await until(pilot, lambda: any("done" in n.message or "not run" in n.message
                                   or "failed" in n.message for n in app._notifications),
                timeout=30, what="the program's run")
