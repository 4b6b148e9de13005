"""The teach mode on the simulated cell (PyBullet, guided by the keys as hand guiding moves a
released part there): a rail and a hexapod program taught through the console's keys, saved
and run from elsewhere, reach the taught pose (rail within 1 mm, top plate within 1 mm /
0.5 deg)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from _program_helpers import enter, guide, latch_and_record_initial, run_program, save, step, view
from _tui_helpers import fake_app, ready, run, settle, until

from engine.programs import move_rail
from engine.programs.moves import pose_distance
from engine.programs.taught import TaughtProgram
from sim.cell import make_sim_cell

#: Where the rail carriage is when the simulated cell starts [m].
RAIL_START: list[float] = []


@pytest.fixture(scope="module")
def cell() -> Iterator[Any]:
    """One simulated cell for the module (each test's console drives it in turn)."""
    c = make_sim_cell(config=None, seed=0)
    RAIL_START[:] = [c.rail.state().position]
    yield c
    c.close()


@pytest.fixture(autouse=True)
def free(cell: Any) -> None:
    """Every test starts from the ready configuration with a free tool changer and the
    carriage where the cell started."""
    if cell.tool_changer.state().locked:
        cell.tool_changer.unlock()
    if cell.arm.state().gravity_compensation:
        cell.arm.set_gravity_compensation(False)
    if abs(cell.rail.state().position - RAIL_START[0]) > 1e-3:
        assert move_rail(cell, RAIL_START[0]).ok
    cell.go_ready()


def test_teach_and_run_a_rail_program_in_the_simulated_cell(tmp_path: Path, cell: Any) -> None:
    app = fake_app(tmp_path, cell_factory=lambda: cell)

    async def go() -> None:
        async with app.run_test(size=(80, 24), notifications=True) as pilot:
            await until(pilot, lambda: app.driver is not None and app.snapshot is not None,
                        timeout=60, what="the simulated cell")
            await ready(pilot)
            await enter(pilot, 0)
            await latch_and_record_initial(pilot, "rail_anchor")
            p0 = app.snapshot.rail_position
            await pilot.press("b")
            await step(pilot, "guide_part")
            await pilot.press("1")
            await until(pilot, lambda: app.snapshot.gravity_compensation)
            await guide(pilot, ["plus", "right", "right", "right", "right"])
            await until(pilot, lambda: abs(app.snapshot.rail_position - p0) > 0.02,
                        what="the carriage guided")
            await pilot.press("b")
            await step(pilot, "record_final")
            await pilot.press("a")
            await step(pilot, "finish")
            final = app.snapshot.rail_position
            await save(pilot, "rail_sim")
            await settle(pilot)
            await pilot.press("2", "1")
            await until(pilot, lambda: not app.snapshot.locked
                        and not app.snapshot.gravity_compensation, what="unlocked")
            fut = app.driver.submit(lambda cell: move_rail(cell, p0))
            await until(pilot, fut.done, timeout=60, what="the rail moved back")
            await run_program(pilot)
            assert any("program rail_sim done" in n.message for n in app._notifications)
            assert app.cell.rail.state().position == pytest.approx(final, abs=1e-3)
            await settle(pilot)

    run(go())


def test_teach_and_run_a_hexapod_program_in_the_simulated_cell(tmp_path: Path,
                                                              cell: Any) -> None:
    app = fake_app(tmp_path, cell_factory=lambda: cell)

    async def go() -> None:
        async with app.run_test(size=(80, 24), notifications=True) as pilot:
            await until(pilot, lambda: app.driver is not None and app.snapshot is not None,
                        timeout=60, what="the simulated cell")
            await ready(pilot)
            await enter(pilot, 2)
            shown = view(app)
            assert shown is not None
            name = shown.part
            await latch_and_record_initial(pilot, "hexapod", name)
            hexapod = app.cell.hexapods[name]
            top0 = hexapod.state().top_pose.copy()
            await pilot.press("b")
            await step(pilot, "guide_part")
            await pilot.press("1")
            await until(pilot, lambda: app.snapshot.gravity_compensation)
            await guide(pilot, ["right", "right", "full_stop", "right"])
            await pilot.press("b")
            await step(pilot, "record_final")
            await pilot.press("a")
            await step(pilot, "finish")
            top1 = hexapod.state().top_pose.copy()
            assert pose_distance(top0, top1)[0] > 0.005           # the plate was guided
            await save(pilot, "plate_sim")
            await settle(pilot)
            program = TaughtProgram.from_payload(app.ctx.store.get("plate_sim").payload)
            await pilot.press("b")
            await step(pilot, "guide_part")
            await guide(pilot, ["left", "comma", "left", "left"])
            await pilot.press("b")
            await until(pilot, lambda: app.snapshot.hexapod_brakes[name], what="engaged")
            await pilot.press("2", "1")
            await until(pilot, lambda: not app.snapshot.locked
                        and not app.snapshot.gravity_compensation, what="unlocked")
            assert pose_distance(hexapod.state().top_pose, top1)[0] > 0.005   # away again
            await run_program(pilot)
            assert any("program plate_sim done" in n.message for n in app._notifications)
            d, a = pose_distance(hexapod.state().top_pose, program.final.value)
            assert d <= 1e-3 and a <= np.radians(0.5)
            await settle(pilot)

    run(go())
