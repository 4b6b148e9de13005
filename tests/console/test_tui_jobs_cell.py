"""Pilot tests of the Jobs screen (queue in the store; a job finished through the real queue
API stands in for a worker) and of the Cell screen (devices; half-block pictures)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from _screen_text import screen_text
from _tui_helpers import fake_app, ready, run, settle, until
from rich.console import Console

from console.tui.screens.cell import CellScreen
from console.tui.screens.dialogs import ConfirmDialog, PromptDialog
from console.tui.screens.jobs import JobsScreen, result_rows
from console.tui.widgets.device_table import DeviceTable
from console.tui.widgets.halfblock_image import HalfblockImage, halfblock_lines
from console.tui.widgets.job_table import JobTable, bar
from engine.jobs import JobQueue
from engine.operations.layouts import accepted, history

RESULT = {"status": "optimal", "hexapods": [{"name": "H1", "base": [0.5, 0.2, 0.0, 0, 0, 0.1]},
                                            {"name": "H2", "base": [0.5, -0.2, 0.0, 0, 0, 0.0]}],
          "workpieces": [], "margins": {"legs": 0.012}, "max_violation": 0.0}


def _extras() -> dict[str, Any]:
    def submit(queue: JobQueue, path: str) -> Any:
        return queue.submit("layout", {"problem": {}, "source": path}, label=Path(path).name)

    def plot(params: dict[str, Any], result: dict[str, Any], out: Path,
             size: tuple[int, int] | None = None) -> None:
        import matplotlib.image as mpimg

        mpimg.imsave(out, np.full((20, 30, 3), 0.5))

    return {"submit_layout": submit, "plot_layout": plot, "default_problem": "cell-a.yaml"}


def test_submit_progress_cancel_result_accept(tmp_path: Path) -> None:
    app = fake_app(tmp_path, cell_factory=None, extras=_extras())
    store = app.ctx.store
    queue = JobQueue(store.db)

    async def go() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            await until(pilot, lambda: app.control_known, what="control")
            await pilot.press("f4")
            await until(pilot, lambda: isinstance(app.screen, JobsScreen))
            await pilot.press("n")
            await until(pilot, lambda: isinstance(app.screen, PromptDialog))
            await pilot.press("enter")
            await settle(pilot)
            jobs = queue.list_jobs()
            assert [j.label for j in jobs] == ["cell-a.yaml"]
            # a worker picks it, reports progress and finishes it
            claim = queue.pick("test-worker")
            assert claim is not None
            queue.report(claim, {"t": 0.0, "iteration": 7, "objective": 1.5, "violation": 1e-3,
                                 "fraction": 0.5})
            table = app.screen.query_one(JobTable)
            await until(pilot, lambda: table.jobs and
                        next(iter(table.jobs.values())).state == "running", what="running")
            await until(pilot, lambda: (next(iter(table.jobs.values())).progress or {})
                        .get("iteration") == 7, what="progress")
            await pilot.pause(0.1)
            text = screen_text(app)
            assert jobs[0].id in text and "cell-a.yaml" in text     # id and label whole
            assert "viol 1.0e-03" in text                           # on the job line
            queue.finish(claim, "succeeded", result=RESULT)
            await until(pilot, lambda: next(iter(table.jobs.values())).state == "succeeded")
            await pilot.press("v")
            await until(pilot, lambda: app.screen.query_one(HalfblockImage).image is not None,
                        what="the layout plot")
            assert app.screen.query_one("#result-table").row_count == 4
            await pilot.press("a")
            await until(pilot, lambda: isinstance(app.screen, ConfirmDialog))
            await pilot.press("y")
            await until(pilot, lambda: accepted(store) is not None, what="the accept")
            assert accepted(store) == (1, RESULT)
            assert [(v.version, v.job) for v in history(store)] == [(1, claim.job_id)]
            # a second job, queued, cancelled from the console
            queue.submit("layout", {"problem": {}}, label="b.yaml")
            await until(pilot, lambda: len(table.jobs) == 2)
            table.move_cursor(row=0)
            await pilot.press("c")
            await until(pilot, lambda: isinstance(app.screen, ConfirmDialog))
            await pilot.press("y")
            await settle(pilot)
            assert sorted(j.state for j in queue.list_jobs()) == ["cancelled", "succeeded"]

    run(go())


def test_result_rows_and_bar() -> None:
    rows = result_rows(RESULT)
    assert rows[0][:4] == ("H1", "0.500", "0.200", "0.000")
    assert rows[-2:] == [("margins", "m, rad", "", "", ""), ("legs", "0.012", "", "", "")]
    assert bar(0.5, 10) == "█████░░░░░  50%" and bar(None) == "-"


def test_halfblock_pixels_use_fg_for_top_and_bg_for_bottom() -> None:
    rgb = np.zeros((4, 2, 3), dtype=np.uint8)
    rgb[0] = [255, 0, 0]       # top row red
    rgb[1] = [0, 0, 255]       # second row blue
    lines = halfblock_lines(rgb, 2, 2)
    seg = lines[0][0]
    assert seg.text == "▀"
    assert seg.style is not None and seg.style.color is not None
    assert seg.style.color.get_truecolor() == (255, 0, 0)
    assert seg.style.bgcolor is not None and seg.style.bgcolor.get_truecolor() == (0, 0, 255)
    # 256-colour terminals get the nearest palette colours
    console = Console(color_system="256", force_terminal=True, width=10)
    ansi = "".join(seg.style.render(seg.text, color_system=console._color_system)
                   for seg in lines[0] if seg.style is not None)
    assert "38;5;" in ansi and "48;5;" in ansi


def test_cell_screen_shows_devices_and_safe_stop(tmp_path: Path) -> None:
    app = fake_app(tmp_path)

    async def go() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            await ready(pilot)
            await pilot.press("f5")
            await until(pilot, lambda: isinstance(app.screen, CellScreen))
            await until(pilot, lambda: app.screen.query_one(DeviceTable).snapshot is not None)
            text = str(app.screen.query_one(DeviceTable).render())
            assert text
            await pilot.press("e")
            await settle(pilot)
            assert app.snapshot is not None and app.snapshot.rail_brakes

    run(go())
