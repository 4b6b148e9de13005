"""Pilot tests of the Teach screen's teach mode (thesis 3.2) on the scripted fake cell: a
reconfiguration program taught by guidance for the rail and for a hexapod through the console's
keys (latch, record the initial pose, release, guide, engage, record the final pose), saved as a
named entry, overwritten with confirmation and run; the same for the table to another index;
the step shown follows changes made elsewhere; a killed console gets the teaching back."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from _program_helpers import (
    enter,
    guide,
    latch_and_record_initial,
    onto,
    run_program,
    save,
    step,
    view,
)
from _screen_text import screen_text
from _tui_helpers import fake_app, ready, run, settle, until

from console.tui.app import make_app
from console.tui.screens.dialogs import ConfirmDialog
from console.tui.widgets.guide_bar import CARTESIAN_STEPS, GuideBar
from engine.fake import default_fake_cell
from engine.operations.teach_program import KeptTeaching
from engine.programs import move_rail, turn_table
from engine.programs.moves import find_component, pose_distance
from engine.programs.taught import TaughtProgram
from engine.remote import CellServer, RemoteCell
from engine.remote.info import new_authkey
from engine.workspace import open_workspace


def test_teach_save_overwrite_and_run_a_rail_program(tmp_path: Path) -> None:
    app = fake_app(tmp_path)

    async def go() -> None:
        async with app.run_test(size=(80, 24), notifications=True) as pilot:
            await ready(pilot)
            store = app.ctx.store
            await enter(pilot, 0)                    # rail
            text = screen_text(app)
            assert "Teach program · rail" in text and "▶ 1 latch onto" in text, text
            assert "a Record" in text and "b Brakes" in text and "p Leave" in text, text
            await latch_and_record_initial(pilot, "rail_anchor")
            assert any("record the initial pose first" in n.message for n in app._notifications)
            p0 = app.snapshot.rail_position
            await pilot.press("b")                    # release the brakes
            await step(pilot, "guide_part", "released")
            assert not app.snapshot.rail_brakes
            # elsewhere: a safe stop engages the brakes; the screen says to release again
            app.driver.submit(lambda cell: cell.safe_stop())
            await step(pilot, "release", "the step after the safe stop")
            assert "▶ 3 release the rail's brakes" in screen_text(app)
            await pilot.press("b")
            await step(pilot, "guide_part")
            await pilot.press("1")                    # hand guiding
            await until(pilot, lambda: app.snapshot.gravity_compensation)
            await guide(pilot, ["plus", "right", "right", "right", "right"])
            await until(pilot, lambda: abs(app.snapshot.rail_position - p0) > 0.02,
                        what="the carriage guided")
            await pilot.press("b")                    # engage
            await step(pilot, "record_final", "engaged")
            await pilot.press("a")
            await step(pilot, "finish", "the final pose recorded")
            final = app.snapshot.rail_position
            text = screen_text(app)
            assert "✓ 5 record final pose" in text and f"{final:.4f} m" in text, text
            await save(pilot, "rail_station_b")
            await settle(pilot)
            first = store.get("rail_station_b")
            assert first.kind == "reconfiguration" and first.version == 1
            assert first.payload["final"]["value"][0] == pytest.approx(final, abs=1e-6)
            assert first.provenance is not None and first.provenance.author
            # the same name again: asked first, then overwritten
            await save(pilot, None)
            await until(pilot, lambda: isinstance(app.screen, ConfirmDialog),
                        what="the overwrite confirmation")
            assert store.get("rail_station_b").version == 1
            await pilot.press("y")
            await settle(pilot)
            assert store.get("rail_station_b").version == 2
            # unlock, gravity compensation off; the rail is moved elsewhere; the program runs
            await pilot.press("2", "1")
            await until(pilot, lambda: not app.snapshot.locked
                        and not app.snapshot.gravity_compensation, what="unlocked")
            fut = app.driver.submit(lambda cell: move_rail(cell, p0))
            await until(pilot, fut.done, timeout=20, what="the rail moved back")
            assert fut.result().ok
            await run_program(pilot)
            assert any("program rail_station_b done" in n.message for n in app._notifications), \
                [n.message for n in app._notifications]
            assert app.cell.rail.state().position == pytest.approx(final, abs=1e-3)
            await pilot.press("p")                    # saved: leaves without asking
            await until(pilot, lambda: app.screen.program is None, what="teach mode left")
            assert "a Mark" in screen_text(app)
            await settle(pilot)

    run(go())


def test_teach_a_hexapod_program_and_get_it_back_after_a_killed_console(
        tmp_path: Path) -> None:
    app = fake_app(tmp_path)

    async def first() -> None:
        async with app.run_test(size=(80, 24), notifications=True) as pilot:
            await ready(pilot)
            await enter(pilot, 2)                    # rail, table, H1
            assert view(app) is not None and view(app).part == "H1"  # type: ignore[union-attr]
            await latch_and_record_initial(pilot, "hexapod", "H1")
            await settle(pilot)
            assert KeptTeaching(app.ctx.workspace).path.exists()

    run(first())                           # the console ends without saving (killed)
    again = fake_app(tmp_path)

    async def second() -> None:
        async with again.run_test(size=(80, 24), notifications=True) as pilot:
            await ready(pilot)
            await until(pilot, lambda: view(again) is not None, what="the teaching back")
            shown = view(again)
            assert shown is not None and shown.part == "H1" and shown.initial != "-"
            assert "initial pose is kept" in shown.instruction
            # a fresh cell: the operator latches again and carries on
            fut = again.driver.submit(onto("hexapod", "H1"))
            await until(pilot, fut.done, timeout=20, what="at the coupling")
            await pilot.press("2")
            await step(pilot, "release")
            top0 = again.cell.hexapods["H1"].state().top_pose.copy()
            await pilot.press("b")
            await step(pilot, "guide_part")
            await pilot.press("1")
            await until(pilot, lambda: again.snapshot.gravity_compensation)
            await guide(pilot, ["right", "right", "full_stop", "right"])   # x, x, y
            await pilot.press("b")
            await step(pilot, "record_final")
            # the wrist's own button A records too
            again.driver.submit(lambda c: c.wrist.press("button_a", True, source="wrist"))
            await step(pilot, "finish")
            top1 = again.cell.hexapods["H1"].state().top_pose.copy()
            assert pose_distance(top0, top1)[0] > 0.005
            await save(pilot, "h1_up")
            await settle(pilot)
            skill = again.ctx.store.get("h1_up")
            program = TaughtProgram.from_payload(skill.payload)
            assert program.part == "H1" and program.part_kind == "hexapod"
            assert not KeptTeaching(again.ctx.workspace).path.exists()
            # guide the plate back, engage, unlock: then run the program
            await pilot.press("b")
            await step(pilot, "guide_part")
            await guide(pilot, ["left", "comma", "left", "left"])
            await pilot.press("b")
            await until(pilot, lambda: again.snapshot.hexapod_brakes["H1"], what="engaged")
            await pilot.press("2", "1")
            await until(pilot, lambda: not again.snapshot.locked
                        and not again.snapshot.gravity_compensation, what="unlocked")
            back = again.cell.hexapods["H1"].state().top_pose
            assert pose_distance(back, top1)[0] > 0.005
            await run_program(pilot)
            assert any("program h1_up done" in n.message for n in again._notifications), \
                [n.message for n in again._notifications]
            d, a = pose_distance(again.cell.hexapods["H1"].state().top_pose,
                                 program.final.value)
            assert d <= 1e-3 and a <= np.radians(0.5)
            await settle(pilot)

    run(second())


def test_the_step_follows_another_client_of_the_cell_server(tmp_path: Path) -> None:
    """The cell server pushes every change; the step shown follows what another client did:
    it latched, released and engaged the brakes, unlocked."""
    ws = open_workspace(tmp_path / "ws")
    key = bytes.fromhex(new_authkey())
    server = CellServer(default_fake_cell(), str(tmp_path / "s.sock"), key)
    server.start()
    app = make_app(ws, lambda: RemoteCell(server.address, key), user="tester")
    other = RemoteCell(server.address, key)

    def panel() -> str:
        return screen_text(app)

    async def go() -> None:
        async with app.run_test(size=(80, 24), notifications=True) as pilot:
            await ready(pilot)
            await until(pilot, lambda: app.driver is not None and app.driver.pushed,
                        what="the server's push")
            await enter(pilot, 0)                                # rail
            await step(pilot, "latch")
            onto("rail_anchor")(other)                           # elsewhere: guided onto it
            other.tool_changer.lock()
            await until(pilot, lambda: "▶ 2 record the initial pose" in panel(),
                        what="the latch shown")
            await pilot.press("a")
            await until(pilot, lambda: "▶ 3 release the rail's brakes" in panel())
            other.rail.release_brakes()                           # elsewhere
            await until(pilot, lambda: "▶ 4 guide the rail" in panel(), what="released")
            other.rail.engage_brakes()                            # elsewhere, not moved
            await until(pilot, lambda: "▶ 3 release the rail's brakes" in panel(),
                        what="engaged")
            other.tool_changer.unlock()                           # elsewhere
            await until(pilot, lambda: "▶ 1 latch onto rail_anchor" in panel(),
                        what="unlocked")
            assert "initial 0.3000 m" in panel() and "pose is kept" in panel(), panel()
            footer = panel().splitlines()[-1]
            for hint in ("a Record", "b Brakes", "s Save", "p Leave", "^q Quit"):
                assert hint in footer, footer
            assert "a Mark" not in footer and "r Rec" not in footer, footer
            kept = KeptTeaching(app.ctx.workspace).path
            assert kept.exists()
            await pilot.press("p")                                # not saved: asks first
            await until(pilot, lambda: isinstance(app.screen, ConfirmDialog))
            await pilot.press("n")
            await pilot.press("x")                                # discard the poses
            await until(pilot, lambda: isinstance(app.screen, ConfirmDialog))
            await pilot.press("y")
            await until(pilot, lambda: "initial -" in panel(), what="the poses discarded")
            await settle(pilot)
            assert not kept.exists()
            await pilot.press("p")                                # nothing left: leaves
            await until(pilot, lambda: app.screen.program is None, what="teach mode left")
            assert "x Discard" in panel().splitlines()[-1] and "a Mark" in panel()

    try:
        run(go())
    finally:
        other.close()
        server.stop()


async def _turn_table_to(pilot: Any, goal: float, radius: float) -> None:
    """Guide the released table to ``goal`` [rad] with the guiding keys: the axis (x or y)
    closest to the handle's tangent, the largest step that does not overshoot."""
    app = pilot.app
    bar = app.screen.query_one(GuideBar)
    for _ in range(60):
        angle = app.snapshot.table_angle
        rest = goal - angle
        if abs(rest) < 0.003:
            return
        tangent = np.array([-np.sin(angle), np.cos(angle)])
        axis = int(np.argmax(np.abs(tangent)))
        fits = [i for i, s in enumerate(CARTESIAN_STEPS) if s * abs(tangent[axis]) <=
                abs(rest) * radius]
        step = max(fits, default=0)
        while bar.axis != axis:
            await pilot.press("full_stop")
        while bar.step_index != step:
            await pilot.press("minus" if bar.step_index > step else "plus")
        await pilot.press("right" if rest * tangent[axis] > 0 else "left")
        await pilot.pause(0.3)
    raise AssertionError(f"the table did not reach {goal:.3f} rad: "
                         f"{app.snapshot.table_angle:.4f} rad")


def test_teach_and_run_a_table_program_to_another_index(tmp_path: Path) -> None:
    app = fake_app(tmp_path)

    async def go() -> None:
        async with app.run_test(size=(80, 24), notifications=True) as pilot:
            await ready(pilot)
            table = app.cell.status()["table"]
            radius = abs(find_component(app.cell, kind="table_handle").coupling[0]
                         - table["centre"][0])
            goal = table["index_angles"][2]
            await enter(pilot, 1)                    # rail, table
            await latch_and_record_initial(pilot, "table_handle")
            await pilot.press("b")                    # retract the plungers
            await step(pilot, "guide_part")
            assert "to an index" in view(app).instruction  # type: ignore[union-attr]
            await pilot.press("1")
            await until(pilot, lambda: app.snapshot.gravity_compensation)
            await _turn_table_to(pilot, goal, radius)
            await pilot.press("b")                    # the plungers engage at the index
            await step(pilot, "record_final", "the plungers engaged")
            await pilot.press("a")
            await step(pilot, "finish")
            await save(pilot, "table_to_2")
            await settle(pilot)
            program = TaughtProgram.from_payload(app.ctx.store.get("table_to_2").payload)
            assert program.final_index == 2
            await pilot.press("2", "1")
            await until(pilot, lambda: not app.snapshot.locked
                        and not app.snapshot.gravity_compensation, what="unlocked")
            fut = app.driver.submit(lambda cell: turn_table(cell, 1))    # elsewhere
            await until(pilot, fut.done, timeout=20, what="the table turned back")
            assert fut.result().ok and app.cell.table.state().index == 1
            await run_program(pilot)
            assert any("program table_to_2 done" in n.message for n in app._notifications), \
                [n.message for n in app._notifications]
            state = app.cell.table.state()
            assert state.index == 2 and state.plungers_engaged
            await settle(pilot)

    run(go())
