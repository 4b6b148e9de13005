"""The Jobs screen: submit a layout problem file, follow every job (state, progress bar with
iteration, objective and constraint violation), cancel, show the result (base poses and
margins, and the layout plot) and accept a solution into the cell.

Jobs run in ``cell worker`` processes (never in the console); this screen only reads and writes
the job queue in the store (:class:`engine.jobs.JobQueue`). A line says whether a worker is
alive (their heartbeats, :mod:`engine.jobs.workers`); ``w`` starts a detached ``cell worker``
when none is (:func:`engine.jobs.launch_worker`), else asks the worker to stop. Accepting a
layout is the engine's use case (:func:`engine.operations.layouts.accept_and_apply`, also
``cell layout accept JOB``): the message says when the cell changes. The layout plot is drawn
for the shape of its box and again when the terminal is resized. The composition root
provides ``extras["submit_layout"]`` and ``extras["plot_layout"]`` (``plot(params, solution,
out_png, size=(columns, rows))``).
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np
from textual import work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.screen import Screen
from textual.timer import Timer
from textual.widgets import DataTable, Footer, ProgressBar, Static

from engine.errors import EngineError
from engine.jobs import (
    NO_WORKER,
    Job,
    JobQueue,
    WorkerStatus,
    figure,
    launch_worker,
    list_workers,
    request_stop,
    worker_line,
)
from engine.operations.layouts import accept_and_apply, job_solution

from ..widgets.halfblock_image import HalfblockImage
from ..widgets.job_table import JobTable
from ..widgets.screen_tabs import ScreenTabs
from .cell import read_png
from .dialogs import ConfirmDialog, PromptDialog

if TYPE_CHECKING:
    from ..app import CellConsole


def result_rows(result: dict[str, Any]) -> list[tuple[str, ...]]:
    """Rows ``(hexapod, x, y, z, yaw°)`` of a layout solution's base poses, then the margins
    (a ``margins`` row, then ``(name, value)``, significant digits)."""
    rows: list[tuple[str, ...]] = []
    for h in result.get("hexapods", []):
        b = list(h.get("base", [])) + [0.0] * 6
        rows.append((str(h.get("name", "")), f"{b[0]:.3f}", f"{b[1]:.3f}", f"{b[2]:.3f}",
                     f"{np.degrees(b[5]):.1f}"))
    margins = dict(result.get("margins", {}))
    if margins:
        rows.append(("margins", "m, rad", "", "", ""))
    for key, value in margins.items():
        rows.append((str(key), figure(value), "", "", ""))
    return rows


def _num(v: Any, spec: str = "") -> str:
    if v is None:
        return "-"
    return format(float(v), spec) if spec else figure(v)


def result_view(kind: str, result: dict[str, Any]) -> list[tuple[str, ...]]:
    """Rows of five cells showing a job's result, whatever its kind."""
    sol = job_solution(kind, result)
    rows: list[tuple[str, ...]] = []
    if kind == "layout_multistart":
        rows.append(("best start", str(result.get("best_start")), _num(result.get("objective")),
                     f"of {result.get('starts')}", ""))
    if sol is not None:
        return rows + result_rows(sol)
    if kind == "layout_batch":
        for i, r in enumerate(result.get("results", [])):
            state = r.get("error") or r.get("status", "")
            rows.append((f"problem {i + 1}", str(state)[:14], _num(r.get("objective")),
                         _num(r.get("max_violation"), ".1e"), ""))
    elif kind == "layout_search":
        best, imp = result.get("best") or {}, result.get("improvement") or {}
        rows.append(("placements", str(result.get("succeeded")), "ok", "", ""))
        if best:
            x, y = (list(best.get("offset", [])) + [0.0, 0.0])[:2]
            rows.append(("best offset", f"{x:+.3f}", f"{y:+.3f}", _num(best.get("cycle_time"),
                                                                       ".2f"), "s"))
        if imp:
            rows.append(("improvement", _num(imp.get("cycle_time"), ".2f") + " s",
                         _num(imp.get("cycle_time_percent"), ".1f") + " %", "", ""))
        for r in result.get("rows", []):
            if not r.get("ok"):
                x, y = (list(r.get("offset", [])) + [0.0, 0.0])[:2]
                rows.append((f"{x:+.2f},{y:+.2f}", "failed", str(r.get("failure", ""))[:12],
                             "", ""))
    return rows


class JobsScreen(Screen[None]):
    """Layout jobs."""

    BINDINGS = [
        Binding("n", "submit", "Submit"),
        Binding("c", "cancel_job", "Cancel"),
        Binding("v", "view", "Results"),
        Binding("a", "accept", "Accept"),
        Binding("w", "worker", "Worker"),
    ]

    def __init__(self) -> None:
        super().__init__()
        self.result: dict[str, Any] | None = None
        self.result_job = ""
        self.job_workers: list[WorkerStatus] = []
        self.plotted_size: tuple[int, int] | None = None
        self._replot: Timer | None = None

    @property
    def console(self) -> CellConsole:
        return cast("CellConsole", self.app)

    @property
    def queue(self) -> JobQueue:
        return JobQueue(self.console.ctx.store.db)

    def compose(self) -> ComposeResult:
        yield ScreenTabs()
        with Vertical():
            yield JobTable()
            yield Static(id="worker-line")
            with Horizontal(id="job-progress"):
                yield Static(id="job-line")
                yield ProgressBar(total=1.0, show_eta=False, id="job-bar")
            with Horizontal(id="job-results"):
                yield DataTable(id="result-table")
                yield HalfblockImage(id="layout-plot")
        yield Footer()

    def on_mount(self) -> None:
        table = self.query_one("#result-table", DataTable)
        table.border_title = "Result"
        table.add_columns("hexapod", "x", "y", "z", "yaw°")
        self.query_one("#layout-plot", HalfblockImage).message = "v: show a result"
        self.query_one(JobTable).focus()
        self.poll()
        self.set_interval(1.0, self.poll)

    def on_store_change(self, stamp: object) -> None:
        """A job submitted, claimed, progressed or ended anywhere: show it at once (when
        shown; the screen polls again when it shows)."""
        if self.is_current:
            self.poll()

    @work(thread=True, exclusive=True, group="jobs-poll", exit_on_error=False)
    def poll(self) -> None:
        try:
            jobs = self.queue.list_jobs()
            workers = list_workers(self.queue.db)
            line = worker_line(self.queue.db)
        except EngineError:
            return
        self.app.call_from_thread(self._polled, jobs, workers, line)

    def _polled(self, jobs: list[Job], workers: list[WorkerStatus] | None = None,
                line: str = "") -> None:
        table = self.query_one(JobTable)
        table.show(jobs)
        self.job_workers = [w for w in workers or [] if w.alive]
        waiting = any(j.state == "queued" for j in jobs)
        hint = "w starts one" if line.startswith(NO_WORKER) else "w stops one"
        text = f"{line} · {hint}" if line else ""
        widget = self.query_one("#worker-line", Static)
        widget.set_class(waiting and line.startswith(NO_WORKER), "-warning")
        widget.update(text)
        self._show_selected()

    def on_data_table_row_highlighted(self, event: DataTable.RowHighlighted) -> None:
        if event.data_table is self.query_one(JobTable):
            self._show_selected()

    def _selected(self) -> Job | None:
        table = self.query_one(JobTable)
        jid = table.selected_id()
        return None if jid is None else table.jobs.get(jid)

    def _show_selected(self) -> None:
        job = self._selected()
        line = self.query_one("#job-line", Static)
        bar = self.query_one("#job-bar", ProgressBar)
        if job is None:
            line.update("no jobs: n submits a layout problem")
            bar.update(progress=0.0)
            return
        p = job.progress or {}
        frac = 1.0 if job.state == "succeeded" else float(p.get("fraction") or 0.0)
        msg = str(p.get("message", "") or job.error or "")
        if job.state == "queued" and not msg:
            msg = "waits for a worker to pick it up"
        if job.state == "running" and p.get("objective") is not None \
                and "objective" not in msg:
            msg += f", f {figure(p['objective'])}"
        if job.state == "running" and p.get("violation") is not None:
            msg += f", viol {float(p['violation']):.1e}"
        line.update(f"{job.id[-6:]} {job.state}: {msg}")
        bar.update(progress=frac)

    # -- actions ----------------------------------------------------------------------------
    def action_submit(self) -> None:
        if not self.console.require_control():
            return
        submit = self.console.ctx.extras.get("submit_layout")
        if submit is None:
            self.notify("layout jobs are not available in this console", severity="error")
            return
        default = str(self.console.ctx.extras.get("default_problem", ""))

        def answered(path: str | None) -> None:
            if path:
                self._submit(path)

        self.app.push_screen(PromptDialog("Layout problem file (YAML)", value=default,
                                          hint="Enter submit · a `cell worker` runs it"),
                             answered)

    @work(thread=True, group="jobs-op", exit_on_error=False)
    def _submit(self, path: str) -> None:
        submit = self.console.ctx.extras["submit_layout"]
        try:
            job = submit(self.queue, path)
        except EngineError as exc:
            self.app.call_from_thread(self.notify, f"not submitted: {exc}", severity="error")
            return
        line = worker_line(self.queue.db)
        self.app.call_from_thread(self.notify, f"submitted {job.id}"
                                  + (f"; {line} (or press w)" if line.startswith(NO_WORKER)
                                     else ""))
        self.poll()

    def action_cancel_job(self) -> None:
        job = self._selected()
        if job is None or not self.console.require_control():
            return
        if job.done:
            self.notify(f"{job.id} already {job.state}")
            return

        def answered(yes: bool | None) -> None:
            if yes:
                self._cancel(job.id)

        self.app.push_screen(ConfirmDialog("Cancel job?", f"{job.id} ({job.label}) is "
                                           f"{job.state}."), answered)

    @work(thread=True, group="jobs-op", exit_on_error=False)
    def _cancel(self, job_id: str) -> None:
        try:
            job = self.queue.cancel(job_id)
        except EngineError as exc:
            self.app.call_from_thread(self.notify, f"cancel failed: {exc}", severity="error")
            return
        self.app.call_from_thread(self.notify, f"{job.id}: {job.state}"
                                  + (" (cancel requested)" if job.cancel_requested else ""))
        self.poll()

    def action_view(self) -> None:
        job = self._selected()
        if job is None:
            return
        if job.state != "succeeded":
            self.notify(f"{job.id} is {job.state}; results come when it succeeded",
                        severity="warning")
            return
        self._view(job.id)

    def on_halfblock_image_resized(self, event: HalfblockImage.Resized) -> None:
        """Draw the shown layout again for the plot's new shape (once the size settles)."""
        if self.result is None or tuple(event.size) == self.plotted_size:
            return
        if self._replot is not None:
            self._replot.stop()
        self._replot = self.set_timer(0.4, lambda: self._view(self.result_job, replot=True))

    def _plot_cells(self) -> tuple[int, int]:
        size = self.query_one("#layout-plot", HalfblockImage).content_size
        return max(size.width, 1), max(size.height, 1)

    @work(thread=True, exclusive=True, group="jobs-view", exit_on_error=False)
    def _view(self, job_id: str, replot: bool = False) -> None:
        queue = self.queue
        try:
            kind = queue.get(job_id).kind
            result = queue.result(job_id)
            params = queue.params(job_id)
        except EngineError as exc:
            self.app.call_from_thread(self.notify, str(exc), severity="error")
            return
        if not replot:
            self.app.call_from_thread(self._show_result, job_id, kind, result)
        solution = job_solution(kind, result)
        plot = self.console.ctx.extras.get("plot_layout")
        if plot is None or solution is None:
            self.app.call_from_thread(self._plot_failed, "a plot is drawn for one layout")
            return
        result = solution
        size = self._plot_cells()
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "layout.png"
            try:
                plot(params, result, out, size=size)   # a separate process draws the figure
                rgb = read_png(out)
            except Exception as exc:  # the table is shown anyway; the plot is optional
                self.app.call_from_thread(self._plot_failed, str(exc))
                return
        self.app.call_from_thread(self._show_plot, rgb, size)

    def _show_result(self, job_id: str, kind: str, result: dict[str, Any]) -> None:
        self.result, self.result_job = job_solution(kind, result), job_id
        table = self.query_one("#result-table", DataTable)
        table.clear()
        for row in result_view(kind, result):
            table.add_row(*row)
        table.border_title = f"Result {job_id} ({result.get('status', kind)})"
        self.query_one("#layout-plot", HalfblockImage).message = "drawing the layout ..."

    def _show_plot(self, rgb: np.ndarray, size: tuple[int, int] | None = None) -> None:
        self.plotted_size = size
        self.query_one("#layout-plot", HalfblockImage).image = rgb

    def _plot_failed(self, reason: str) -> None:
        self.query_one("#layout-plot", HalfblockImage).message = f"no plot: {reason}"[:60]

    def action_worker(self) -> None:
        """Start a detached `cell worker` when none is alive, else offer to stop one."""
        if not self.console.require_control():
            return
        if self.job_workers:
            w = self.job_workers[0]

            def stop(yes: bool | None) -> None:
                if yes:
                    self._stop_worker(w.id)

            doing = f"its job {w.job} goes back to the queue" if w.job else "it is idle"
            self.app.push_screen(ConfirmDialog("Stop the worker?", f"worker pid {w.pid} on "
                                               f"{w.host} stops gracefully ({doing})."), stop)
            return

        def start(yes: bool | None) -> None:
            if yes:
                self._start_worker()

        self.app.push_screen(ConfirmDialog(
            "Start a worker?", "Starts `cell worker` detached: it keeps running when the "
            "console closes; w again stops it (or `cell jobs stop-worker PID`)."), start)

    @work(thread=True, group="jobs-op", exit_on_error=False)
    def _start_worker(self) -> None:
        ctx = self.console.ctx
        try:
            w = launch_worker(ctx.store.db, [*ctx.run_command, "worker"], ctx.workspace.root)
        except (EngineError, OSError) as exc:
            self.app.call_from_thread(self.notify, f"worker not started: {exc}",
                                      severity="error")
            return
        self.app.call_from_thread(self.notify, f"worker pid {w.pid} starting (log {w.log})")
        self.poll()

    @work(thread=True, group="jobs-op", exit_on_error=False)
    def _stop_worker(self, worker: str) -> None:
        try:
            w = request_stop(self.console.ctx.store.db, worker)
        except EngineError as exc:
            self.app.call_from_thread(self.notify, f"worker not stopped: {exc}",
                                      severity="error")
            return
        self.app.call_from_thread(self.notify, f"worker pid {w.pid} asked to stop")
        self.poll()

    def action_accept(self) -> None:
        if not self.console.require_control():
            return
        if self.result is None:
            self.notify("show the result of a layout job first (v): batches and searches "
                        "hold no single layout to accept", severity="warning")
            return
        job_id = self.result_job

        def answered(yes: bool | None) -> None:
            if yes:
                self._accept(job_id)

        self.app.push_screen(ConfirmDialog("Accept this layout?",
                                           f"Place the hexapods of the cell as job {job_id} "
                                           "found (a new version of the cell's layout): the "
                                           "cell server builds the cell on it at once when "
                                           "the cell is idle, else when the current run "
                                           "ends."), answered)

    @work(thread=True, group="jobs-op", exit_on_error=False)
    def _accept(self, job_id: str) -> None:
        ctx = self.console.ctx
        try:
            done = accept_and_apply(ctx.store, ctx.workspace.root, job_id)
        except (EngineError, OSError) as exc:
            self.app.call_from_thread(self.notify, f"not accepted: {exc}", severity="error")
            return
        self.app.call_from_thread(self.notify, done.message, timeout=10,
                                  severity="error" if done.when == "failed" else "information")
