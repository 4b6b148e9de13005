"""The layout job runners of engine.operations.layout_jobs with toy solvers: progress records,
the share done, the pool and the operator's cancel (real queue, real spawned pool, the worker
in-process). The real solvers run as jobs in tests/console/test_cli_layout_multi.py,
test_cli_search.py and test_cli_jobs.py."""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import pytest

from engine.jobs import InlineExecutor, JobCancelled, JobContext, JobKind, JobQueue, Worker
from engine.operations.layout_jobs import IterationProgress, PoolJob, round_span, run_layout
from engine.parallel import Result
from engine.store import Database


def square(item: dict[str, Any]) -> dict[str, Any]:
    """Pool task: ``x * x`` after ``sleep`` seconds; fails for negative ``x``."""
    time.sleep(float(item.get("sleep", 0.0)))
    if item["x"] < 0:
        raise ValueError(f"negative x {item['x']}")
    return {"status": "ok", "objective": float(item["x"] ** 2)}


def squares(params: dict[str, Any], map_fn: Callable[[Any, Sequence[Any]], list[Result]],
            progress: Callable[[str], None]) -> dict[str, Any]:
    """Pool solver: the squares of ``params["xs"]``."""
    progress(f"squares of {len(params['xs'])} numbers")
    items = [{"x": x, "sleep": params.get("sleep", 0.0)} for x in params["xs"]]
    results = map_fn(square, items)
    return {"values": [r.value["objective"] if r.ok else r.error for r in results]}


def line(value: dict[str, Any]) -> tuple[float | None, str]:
    return value["objective"], value["status"]


def descend(params: dict[str, Any], *, progress: Callable[[str], None],
            on_iteration: Callable[[int, float, float], bool],
            on_stage: Callable[[str, int, int | None, int, int], None]) -> dict[str, Any]:
    """Toy optimiser: ``rounds`` collision rounds (None: told only at the end, 2 of them) of
    ``starts`` solves of ``iterations`` iterations each; stops when told."""
    progress("descending")
    rounds = params.get("rounds", 1)
    last = (2 if rounds is None else int(rounds)) - 1
    for r in range(last + 1):
        for start in range(int(params["starts"])):
            on_stage("start", r, rounds, start, int(params["starts"]))
            if _solve(params, on_iteration):
                return {"status": "iteration_limit", "objective": math.nan}
    if params.get("elastic"):
        on_stage("elastic", last, rounds, 0, 2)
        _solve(params, on_iteration)
    return {"status": "optimal", "objective": 0.25}


def _solve(params: dict[str, Any], on_iteration: Callable[[int, float, float], bool]) -> bool:
    """One toy IPOPT solve; True when told to stop."""
    for k in range(int(params["iterations"])):
        time.sleep(float(params.get("sleep", 0.0)))
        if on_iteration(k, 1.0 / (k + 1), 10.0 ** -k):
            return True
    return False


POOL = PoolJob(squares, "number", line)
LAYOUT = JobKind("descend", lambda ctx: run_layout(ctx, optimise=descend))


@pytest.fixture()
def queue(tmp_path: Path) -> JobQueue:
    return JobQueue(Database(tmp_path / "store"))


def _context(queue: JobQueue, kind: str, params: dict[str, Any]) -> JobContext:
    job = queue.submit(kind, params)
    claim = queue.pick("test-worker")
    assert claim is not None and claim.job_id == job.id
    return JobContext(queue, claim, min_interval=0.0)


def test_pool_job_reports_one_record_per_task_and_names_its_pool(queue: JobQueue) -> None:
    ctx = _context(queue, "squares", {"xs": [1, 2, -3, 4], "workers": 2})
    result = POOL(ctx)
    assert result["values"][:2] == [1.0, 4.0] and result["values"][3] == 16.0
    assert result["values"][2] == "ValueError: negative x -3"
    assert (result["pool"], result["workers"]) == ("local", 2)
    history = queue.progress_history(ctx.job_id)
    messages = [r["message"] for r in history if r["message"]]
    assert messages[0] == "squares of 4 numbers" and messages[-1] == "done"
    done = sorted(m for m in messages if m.startswith("number "))
    assert done == ["number 1/4: ok", "number 2/4: ok", "number 3/4: ValueError: negative x -3",
                    "number 4/4: ok"]
    fractions = [r["fraction"] for r in history if r["fraction"] is not None]
    assert fractions[0] == 0.0 and fractions[-1] == 1.0
    assert fractions == sorted(fractions) and 0.99 in fractions
    assert [r["iteration"] for r in history if r["iteration"] is not None] == [1, 2, 3, 4]


def _steps(queue: JobQueue, job_id: str) -> list[dict[str, Any]]:
    return [r for r in queue.progress_history(job_id) if r["iteration"] is not None]


def test_run_layout_counts_iterations_over_all_starts(queue: JobQueue) -> None:
    ctx = _context(queue, "descend", {"starts": 2, "iterations": 3})
    assert run_layout(ctx, optimise=descend) == {"status": "optimal", "objective": 0.25}
    history = queue.progress_history(ctx.job_id)
    steps = _steps(queue, ctx.job_id)
    assert [(r["iteration"], r["objective"]) for r in steps] == [
        (1, 1.0), (2, 0.5), (3, 1 / 3), (3, None), (4, 1.0), (5, 0.5), (6, 1 / 3)]
    messages = [r["message"] for r in steps]
    assert messages[:3] == ["start 1/2, iteration 1", "start 1/2, iteration 2",
                            "start 1/2, iteration 3"]
    assert messages[3:] == ["start 2/2", "start 2/2, iteration 1", "start 2/2, iteration 2",
                            "start 2/2, iteration 3"]
    assert history[-1]["message"] == "done: optimal, objective 0.25"
    assert history[-1]["fraction"] == 1.0


def test_progress_grows_with_every_iteration_and_start_and_never_goes_back(
        queue: JobQueue) -> None:
    """Regression (issue 13): the bar jumped 0 % -> 99 % (the collision rounds of a
    one-start problem counted as further starts)."""
    ctx = _context(queue, "descend", {"starts": 3, "iterations": 40, "rounds": None,
                                      "elastic": True})
    run_layout(ctx, optimise=descend)
    fractions = [r["fraction"] for r in _steps(queue, ctx.job_id)]
    assert fractions == sorted(fractions)             # monotone
    assert all(0.0 < f < 0.99 for f in fractions)     # never "done" before it is
    # every iteration of a start moves the bar (an elastic re-solve holds it near its round's
    # end), and the first start ends well before the halfway mark
    moving = [r["fraction"] for r in _steps(queue, ctx.job_id) if r["objective"] is not None
              and "elastic" not in r["message"]]
    assert len(set(moving)) == len(moving)
    first = [r["fraction"] for r in _steps(queue, ctx.job_id)
             if r["message"].startswith("round 1, start 1/3")]
    assert 0.25 / 6 < first[-1] < 0.25 / 3            # round 1 is 25 %, a third per start
    messages = {r["message"].split(", iteration")[0] for r in _steps(queue, ctx.job_id)}
    assert {"round 1, start 3/3", "round 2, start 1/3", "round 2, elastic re-solve 1/2"} \
        <= messages


def test_round_spans_tile_the_bar_below_one() -> None:
    assert [round_span(r, 2) for r in range(2)] == [(0.0, 0.5), (0.5, 1.0)]
    spans = [round_span(r, None) for r in range(6)]
    assert spans[0] == (0.0, 0.25)
    assert all(a[1] == pytest.approx(b[0]) for a, b in zip(spans, spans[1:], strict=False))
    assert spans[-1][1] < 1.0


def test_iteration_progress_asks_the_solver_to_stop_once_cancelled(queue: JobQueue) -> None:
    ctx = _context(queue, "descend", {"starts": 1, "iterations": 100})
    hook = IterationProgress(ctx, 1)
    assert hook(0, 1.0, 1.0) is False
    queue.cancel(ctx.job_id)
    assert hook(1, 0.5, 0.1) is True                # the write read the cancel flag
    with pytest.raises(JobCancelled):
        ctx.check()


@pytest.fixture()
def worker(queue: JobQueue) -> Iterator[Worker]:
    registry = {"squares": JobKind("squares", POOL), "descend": LAYOUT}
    w = Worker(queue.db, registry, InlineExecutor(), 0.05, lease=5.0, grace=0.5)
    thread = threading.Thread(target=w.run, daemon=True)
    thread.start()
    yield w
    w.stop()
    thread.join(timeout=10.0)
    assert not thread.is_alive()


def _wait(queue: JobQueue, job_id: str, until: Callable[[Any], bool], timeout: float = 60.0
          ) -> Any:
    deadline = time.monotonic() + timeout
    while True:
        job = queue.get(job_id)
        if until(job):
            return job
        assert time.monotonic() < deadline, job
        time.sleep(0.05)


def test_cancel_drops_the_remaining_tasks(queue: JobQueue, worker: Worker) -> None:
    job = queue.submit("squares", {"xs": list(range(8)), "sleep": 0.5, "workers": 1})
    _wait(queue, job.id, lambda j: (j.progress or {}).get("iteration"))   # a task is done
    queue.cancel(job.id)
    done = _wait(queue, job.id, lambda j: j.done)
    assert done.state == "cancelled"
    finished = [r for r in queue.progress_history(job.id)
                if (r["message"] or "").startswith("number ")]
    assert 1 <= len(finished) < 8


def test_cancel_stops_a_layout_job_at_the_next_iteration(queue: JobQueue,
                                                         worker: Worker) -> None:
    job = queue.submit("descend", {"starts": 1, "iterations": 1000, "sleep": 0.01})
    _wait(queue, job.id, lambda j: ((j.progress or {}).get("iteration") or 0) >= 5)
    t0 = time.monotonic()
    queue.cancel(job.id)
    done = _wait(queue, job.id, lambda j: j.done)
    assert done.state == "cancelled" and time.monotonic() - t0 < 5.0
    last = queue.progress_history(job.id)[-1]
    assert last["iteration"] < 1000
