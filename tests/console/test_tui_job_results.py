"""The Jobs screen shows the result of every job kind, and accepts only a single layout (a
batch or a search holds none; a multi-start holds its best start's) into the store."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from _tui_helpers import fake_app, run, settle, until

from console.tui.screens.dialogs import ConfirmDialog
from console.tui.screens.jobs import JobsScreen, result_view
from console.tui.widgets.job_table import JobTable
from engine.jobs import JobQueue
from engine.operations.layouts import accepted, current, job_solution

SOLUTION = {"status": "optimal", "hexapods": [{"name": "H1", "base": [0.5, 0.2, 0, 0, 0, 0]}],
            "margins": {"legs": 0.01}, "max_violation": 0.0}
MULTI = {"status": "optimal", "starts": 4, "best_start": 2, "objective": 0.25,
         "solution": SOLUTION, "runs": []}
BATCH = {"problems": 2, "results": [{"status": "optimal", "objective": 0.3,
                                     "max_violation": 1e-10}, {"error": "worker died"}]}
SEARCH = {"succeeded": 8, "best": {"offset": [0.3, 0.1], "cycle_time": 46.4},
          "improvement": {"cycle_time": 5.84, "cycle_time_percent": 11.3},
          "rows": [{"ok": False, "offset": [-0.3, -0.1], "failure": "unreachable"}]}


def test_every_kind_has_a_view_and_only_layouts_a_solution() -> None:
    assert job_solution("layout", SOLUTION) is SOLUTION
    assert job_solution("layout_multistart", MULTI) is SOLUTION
    assert job_solution("layout_multistart", {**MULTI, "solution": None}) is None
    assert job_solution("layout_batch", BATCH) is None
    assert job_solution("layout_search", SEARCH) is None
    multi = result_view("layout_multistart", MULTI)
    assert multi[0][:3] == ("best start", "2", "0.25") and multi[1][0] == "H1"
    batch = result_view("layout_batch", BATCH)
    assert [r[1] for r in batch] == ["optimal", "worker died"]
    search = result_view("layout_search", SEARCH)
    assert ("best offset", "+0.300", "+0.100", "46.40", "s") in search
    assert search[-1][1:3] == ("failed", "unreachable")


def _finish(queue: JobQueue, kind: str, result: dict[str, Any]) -> str:
    job = queue.submit(kind, {"problem": {}}, label=f"{kind}.yaml")
    claim = queue.pick("test-worker")
    assert claim is not None
    queue.finish(claim, "succeeded", result=result)
    return job.id


def test_accept_takes_a_multistart_solution_and_refuses_a_batch(tmp_path: Path) -> None:
    app = fake_app(tmp_path, cell_factory=None)
    store = app.ctx.store
    queue = JobQueue(store.db)
    _finish(queue, "layout_batch", BATCH)
    multi = _finish(queue, "layout_multistart", MULTI)

    async def go() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            await until(pilot, lambda: app.control_known, what="control")
            await pilot.press("f4")
            await until(pilot, lambda: isinstance(app.screen, JobsScreen))
            table = app.screen.query_one(JobTable)
            await until(pilot, lambda: len(table.jobs) == 2, what="the jobs")
            table.move_cursor(row=0)                  # newest first: the multi-start
            await pilot.press("v")
            await settle(pilot)
            assert app.screen.query_one("#result-table").row_count == 4
            await pilot.press("a")
            await until(pilot, lambda: isinstance(app.screen, ConfirmDialog))
            await pilot.press("y")
            await until(pilot, lambda: accepted(store) is not None, what="the accept")
            assert accepted(store) == (1, SOLUTION)
            layout = current(store)
            assert layout is not None and (layout.job, layout.kind) == (multi, "layout_multistart")
            table.move_cursor(row=1)                  # the batch
            await pilot.press("v")
            await settle(pilot)
            assert app.screen.query_one("#result-table").row_count == 2
            await pilot.press("a")
            await settle(pilot)
            assert not isinstance(app.screen, ConfirmDialog)
            assert accepted(store) == (1, SOLUTION)   # nothing more was accepted

    run(go())
