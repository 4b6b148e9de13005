"""The worker loop in-process with toy job kinds: success, failure, cancel, graceful stop,
pick-up latency. (Real `cell worker` processes killed mid-job: tests/console/test_cli_jobs.py.)"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from engine.errors import BadInput
from engine.jobs import InlineExecutor, JobContext, JobKind, JobQueue, Worker
from engine.store import Database


def count(ctx: JobContext) -> dict[str, Any]:
    """Toy runner: ``steps`` iterations of ``sleep`` seconds, reporting each; may fail."""
    steps, pause = int(ctx.params.get("steps", 3)), float(ctx.params.get("sleep", 0.0))
    for k in range(steps):
        ctx.report(iteration=k + 1, objective=1.0 / (k + 1), violation=0.0,
                   fraction=(k + 1) / steps)
        time.sleep(pause)
    if ctx.params.get("fail"):
        raise ValueError("the toy job was told to fail")
    return {"steps": steps}


REGISTRY = {"count": JobKind("count", count, lambda r: {"steps": r["steps"]})}


@pytest.fixture()
def db(tmp_path: Path) -> Database:
    return Database(tmp_path / "store")


@pytest.fixture()
def running_worker(db: Database) -> Iterator[Worker]:
    worker = Worker(db, REGISTRY, InlineExecutor(), 0.05, lease=2.0, grace=0.2)
    thread = threading.Thread(target=worker.run, daemon=True)
    thread.start()
    yield worker
    worker.stop()
    thread.join(timeout=5.0)
    assert not thread.is_alive()


def _wait(queue: JobQueue, job_id: str, states: set[str], timeout: float = 5.0) -> None:
    deadline = time.monotonic() + timeout
    while queue.get(job_id).state not in states:
        assert time.monotonic() < deadline, queue.get(job_id)
        time.sleep(0.02)


def test_runs_a_job_once_and_stores_result_and_summary(db: Database) -> None:
    queue = JobQueue(db)
    job = queue.submit("count", {"steps": 4})
    other = queue.submit("unknown-kind", {})
    assert Worker(db, REGISTRY, poll_interval=0.05).run(once=True) == 1
    done = queue.get(job.id)
    assert done.state == "succeeded" and done.summary == {"steps": 4}
    assert queue.result(job.id) == {"steps": 4}
    assert [a["outcome"] for a in done.attempts] == ["succeeded"]
    assert queue.progress_history(job.id)[-1]["iteration"] == 4
    assert queue.get(other.id).state == "queued"  # left for a worker that knows the kind


def test_a_failing_runner_fails_the_job_not_the_worker(db: Database) -> None:
    queue = JobQueue(db)
    bad = queue.submit("count", {"steps": 1, "fail": True})
    good = queue.submit("count", {"steps": 1})
    assert Worker(db, REGISTRY, poll_interval=0.05).run(once=True) == 2
    failed = queue.get(bad.id)
    assert failed.state == "failed" and "told to fail" in (failed.error or "")
    assert queue.get(good.id).state == "succeeded"


def test_pick_up_latency_is_below_one_second(db: Database, running_worker: Worker) -> None:
    queue = JobQueue(db)
    time.sleep(0.1)
    latencies = []
    for _ in range(3):
        job = queue.submit("count", {"steps": 1})
        _wait(queue, job.id, {"succeeded"})
        info = queue.get(job.id)
        assert info.started_at is not None
        latencies.append(info.started_at - info.submitted_at)
    assert max(latencies) < 1.0, latencies


def test_cancel_stops_a_running_job(db: Database, running_worker: Worker) -> None:
    queue = JobQueue(db)
    job = queue.submit("count", {"steps": 1000, "sleep": 0.01})
    _wait(queue, job.id, {"running"})
    t0 = time.monotonic()
    queue.cancel(job.id)
    _wait(queue, job.id, {"cancelled"})
    assert time.monotonic() - t0 < 1.0
    assert queue.get(job.id).attempts[-1]["outcome"] == "cancelled"


def test_stop_releases_a_long_job_after_the_grace_time(db: Database) -> None:
    queue = JobQueue(db)
    job = queue.submit("count", {"steps": 1000, "sleep": 0.01})
    worker = Worker(db, REGISTRY, poll_interval=0.05, lease=2.0, grace=0.2)
    thread = threading.Thread(target=worker.run, daemon=True)
    thread.start()
    _wait(queue, job.id, {"running"})
    worker.stop()
    thread.join(timeout=5.0)
    info = queue.get(job.id)
    assert info.state == "queued" and info.attempts[-1]["outcome"] == "released"
    assert Worker(db, REGISTRY, poll_interval=0.05).queue.pick("next") is not None


def test_worker_validates_its_configuration(db: Database) -> None:
    with pytest.raises(BadInput):
        Worker(db, {}, poll_interval=0.1)
    with pytest.raises(BadInput):
        Worker(db, REGISTRY, poll_interval=0.0)
    with pytest.raises(BadInput):
        Worker(db, REGISTRY, lease=1.0, heartbeat_interval=2.0)
