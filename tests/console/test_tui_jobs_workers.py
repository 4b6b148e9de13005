"""The Jobs screen (issue 13): whether a worker is alive and a key that starts and stops one
(a real detached ``cell worker``), figures with their significant digits, and a layout plot
drawn by the real plot process that fills its box and is drawn again when the terminal is
resized."""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from functools import partial
from importlib.resources import files
from pathlib import Path
from typing import Any

from _screen_text import screen_text
from _tui_helpers import fake_app, run, settle, until

from console.composition.tui import PLOT_LAYOUT_COMMAND
from console.tui.layout_plot import plot_layout_in_process
from console.tui.screens.dialogs import ConfirmDialog
from console.tui.screens.jobs import JobsScreen
from console.tui.widgets.halfblock_image import HalfblockImage
from console.tui.widgets.job_table import JobTable
from engine.jobs import JobContext, JobQueue, list_workers, request_stop
from engine.operations.layout_jobs import run_layout
from engine.provenance import pid_alive
from sim.layout.jobs import summarise_layout

PROBLEM = files("sim.cell") / "data" / "headlights_problem.yaml"
SOLUTION = files("sim.cell") / "data" / "headlights_solution.json"


def test_the_screen_says_no_worker_runs_and_w_starts_and_stops_one(tmp_path: Path) -> None:
    app = fake_app(tmp_path, cell_factory=None)
    queue = JobQueue(app.ctx.store.db)

    def line() -> str:
        return str(app.screen.query_one("#worker-line").render())

    async def go() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            await until(pilot, lambda: app.control_known, what="control")
            await pilot.press("f4")
            await until(pilot, lambda: isinstance(app.screen, JobsScreen))
            # queued from elsewhere (a kind no worker runs: it stays queued)
            queue.submit("waits", {}, label="waits.yaml")
            await until(pilot, lambda: "waits.yaml" in screen_text(app), what="the job")
            assert "no worker running — start one with `cell worker` · w starts one" \
                in screen_text(app)
            assert app.screen.query_one("#worker-line").has_class("-warning")
            await pilot.press("w")
            await until(pilot, lambda: isinstance(app.screen, ConfirmDialog))
            await pilot.press("y")
            await until(pilot, lambda: "1 worker alive (pid" in line(), timeout=90.0,
                        what="the worker's first heartbeat")
            [worker] = [w for w in list_workers(queue.db) if w.alive]
            assert f"pid {worker.pid}" in screen_text(app)
            assert not app.screen.query_one("#worker-line").has_class("-warning")
            await pilot.press("w")                        # alive: w offers to stop it
            await until(pilot, lambda: isinstance(app.screen, ConfirmDialog))
            await pilot.press("y")
            await until(pilot, lambda: line().startswith("no worker running"), timeout=30.0,
                        what="the worker to stop")
            await until(pilot, lambda: not pid_alive(worker.pid), timeout=10.0,
                        what="the worker's process to end")

    run(go())


def test_a_worker_stopped_elsewhere_disappears_from_the_screen(tmp_path: Path) -> None:
    """A stop requested with the CLI's API (another terminal) reaches the worker the console
    started, and the screen shows it gone."""
    app = fake_app(tmp_path, cell_factory=None)
    queue = JobQueue(app.ctx.store.db)

    async def go() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            await until(pilot, lambda: app.control_known, what="control")
            await pilot.press("f4")
            await until(pilot, lambda: isinstance(app.screen, JobsScreen))
            await pilot.press("w")
            await until(pilot, lambda: isinstance(app.screen, ConfirmDialog))
            await pilot.press("y")
            await until(pilot, lambda: any(w.alive for w in list_workers(queue.db)),
                        timeout=90.0, what="the worker")
            await until(pilot, lambda: "1 worker alive" in screen_text(app), timeout=5.0)
            request_stop(queue.db, str(list_workers(queue.db)[0].pid))
            await until(pilot, lambda: "no worker running" in screen_text(app), timeout=30.0,
                        what="the screen to show it gone")

    run(go())


def _optimiser(objective: float) -> Callable[..., dict[str, Any]]:
    def optimise(params: dict[str, Any], *, progress: Callable[[str], None],
                 on_iteration: Callable[[int, float, float], bool],
                 on_stage: Callable[..., None]) -> dict[str, Any]:
        on_stage("start", 0, 1, 0, 1)
        for k in range(3):
            on_iteration(k, objective * (3 - k), 0.0)
        return {**json.loads(SOLUTION.read_text(encoding="utf-8")), "objective": objective}

    return optimise


def test_figures_keep_their_significant_digits(tmp_path: Path) -> None:
    """Regression (issue 13): "succeeded: done: optimal, objective 0" for 0.00148."""
    app = fake_app(tmp_path, cell_factory=None)
    queue = JobQueue(app.ctx.store.db)

    async def go() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            await until(pilot, lambda: app.control_known, what="control")
            await pilot.press("f4")
            await until(pilot, lambda: isinstance(app.screen, JobsScreen))
            # a worker elsewhere runs the job with the real runner
            job = queue.submit("layout", {"starts": 1}, label="hl.yaml")
            claim = queue.pick("test-worker")
            assert claim is not None
            result = run_layout(JobContext(queue, claim, min_interval=0.0),
                                optimise=_optimiser(0.0014815866979187328))
            queue.finish(claim, "succeeded", result=result, summary=summarise_layout(result))

            def table_row() -> str:
                lines = [ln for ln in screen_text(app).splitlines() if "hl.yaml" in ln]
                return lines[0] if lines else ""

            await until(pilot, lambda: "succeeded" in table_row(), what="the table row")
            assert "0.00148" in table_row()                     # the objective column
            await until(pilot, lambda: "objective 0.00148" in screen_text(app),
                        what="the job line")
            assert f"{job.id[-6:]} succeeded: done: optimal, objective 0.00148" \
                in screen_text(app)
            assert app.screen.query_one(JobTable).jobs[job.id].state == "succeeded"

    run(go())


def _painted(image: HalfblockImage) -> tuple[int, int]:
    """Columns and rows of the widget the picture covers (not letterbox blanks)."""
    width, height = image.content_size.width, image.content_size.height
    lines = image._lines(width, height)
    cols = max(sum(len(s.text) for s in line if s.text == "▀") for line in lines)
    rows = sum(any(s.text == "▀" for s in line) for line in lines)
    return cols, rows


def test_the_layout_plot_fills_its_box_and_is_drawn_again_on_resize(tmp_path: Path) -> None:
    """Regression (issue 13): the plot stayed ~16 cells wide at 120x40."""
    sizes: list[tuple[int, int] | None] = []

    def plot(params: dict[str, Any], result: dict[str, Any], out: Path,
             size: tuple[int, int] | None = None) -> None:
        sizes.append(size)
        partial(plot_layout_in_process, command=PLOT_LAYOUT_COMMAND)(params, result, out,
                                                                     size=size)

    app = fake_app(tmp_path, cell_factory=None, extras={"plot_layout": plot})
    queue = JobQueue(app.ctx.store.db)
    job = queue.submit("layout", {"problem": {}, "source": str(PROBLEM)}, label="hl.yaml")
    claim = queue.pick("test-worker")
    assert claim is not None
    queue.finish(claim, "succeeded", result=json.loads(SOLUTION.read_text(encoding="utf-8")))

    async def go() -> None:
        async with app.run_test(size=(120, 40)) as pilot:
            await until(pilot, lambda: app.control_known, what="control")
            await pilot.press("f4")
            await until(pilot, lambda: isinstance(app.screen, JobsScreen))
            await until(pilot, lambda: job.id in app.screen.query_one(JobTable).jobs)
            await pilot.press("v")
            image = app.screen.query_one("#layout-plot", HalfblockImage)
            await until(pilot, lambda: image.image is not None, timeout=60.0,
                        what="the plot")
            box = image.content_size
            assert sizes == [(box.width, box.height)]
            cols, rows = _painted(image)
            assert box.width >= 60 and box.height >= 12
            # it fills the box in one direction and nearly in the other
            assert max(cols / box.width, rows / box.height) > 0.97
            assert min(cols / box.width, rows / box.height) > 0.75, (cols, rows, box)
            wide = image.image.shape
            await pilot.resize_terminal(80, 24)
            await until(pilot, lambda: len(sizes) == 2 and image.image is not None
                        and image.image.shape != wide, timeout=60.0, what="the new plot")
            box = image.content_size
            assert sizes[-1] == (box.width, box.height)
            cols, rows = _painted(image)
            assert min(cols / box.width, rows / box.height) > 0.75, (cols, rows, box)
            await settle(pilot)
            assert not math.isnan(cols)

    run(go())
