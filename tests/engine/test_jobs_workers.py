"""Which workers are alive (issue 13): heartbeats in the job store, stop requests through the
store, a worker killed outright seen as gone at once on its host, and a detached launch that
dies at start seen with the last line of its log. Real store, real worker loops and real
processes."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from engine.errors import NotFound
from engine.jobs import (
    NO_WORKER,
    InlineExecutor,
    JobContext,
    JobKind,
    JobQueue,
    Worker,
    launch_worker,
    list_workers,
    recent_launches,
    request_stop,
    worker_line,
)
from engine.jobs.workers import beat
from engine.store import Database


def slow(ctx: JobContext) -> dict[str, Any]:
    """Toy runner: reports until told to stop or ``steps`` are done."""
    for k in range(int(ctx.params.get("steps", 50))):
        ctx.report(iteration=k + 1)
        time.sleep(0.05)
    return {}


REGISTRY = {"slow": JobKind("slow", slow)}


def _until(what: str, ok: Callable[[], bool], timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while not ok():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)


@pytest.fixture()
def db(tmp_path: Path) -> Database:
    return Database(tmp_path / "store")


def test_a_worker_beats_while_it_runs_and_shows_its_job(db: Database) -> None:
    assert worker_line(db) == NO_WORKER == "no worker running — start one with `cell worker`"
    w = Worker(db, REGISTRY, InlineExecutor(), 0.05, lease=5.0, grace=0.5, beat_interval=0.2)
    thread = threading.Thread(target=w.run, daemon=True)
    thread.start()
    _until("the first beat", lambda: any(x.alive for x in list_workers(db)))
    [status] = list_workers(db)
    assert (status.id, status.pid, status.kinds, status.job) == (w.owner, os.getpid(),
                                                                ("slow",), None)
    assert worker_line(db) == f"1 worker alive (pid {os.getpid()})"
    job = JobQueue(db).submit("slow", {"steps": 40})
    _until("its job in the beat", lambda: list_workers(db)[0].job == job.id)
    beats = list_workers(db)[0].beat_at
    _until("a later beat", lambda: list_workers(db)[0].beat_at > beats)   # also mid-job
    w.stop()
    thread.join(timeout=10.0)
    assert not thread.is_alive()
    assert list_workers(db) == []                    # a stopped worker removes its beat
    assert worker_line(db) == NO_WORKER


def test_a_stop_request_in_the_store_stops_the_worker(db: Database) -> None:
    w = Worker(db, REGISTRY, InlineExecutor(), 0.05, lease=5.0, grace=0.5, beat_interval=0.1)
    thread = threading.Thread(target=w.run, daemon=True)
    thread.start()
    _until("the first beat", lambda: bool(list_workers(db)))
    with pytest.raises(NotFound, match="`cell jobs status` lists the workers"):
        request_stop(db, "nobody")
    asked = request_stop(db, w.owner[:6])            # a unique prefix is enough
    assert asked.stop_requested
    assert "1 stopping" in worker_line(db)
    thread.join(timeout=10.0)
    assert not thread.is_alive() and w.stopping
    assert list_workers(db) == []


def test_an_old_beat_or_a_dead_process_is_not_alive(db: Database) -> None:
    now = time.time()
    beat(db, "elsewhere:1:aaaa", kinds=["slow"], started_at=now - 100, now=now - 13.0,
         job=None)
    assert [w.alive for w in list_workers(db)] == [False]      # older than STALE_AFTER
    assert worker_line(db) == NO_WORKER
    # a beat of this host whose process is gone (SIGKILL: no goodbye) is not alive at once
    code = ("import sys, time; from engine.store import Database; "
            "from engine.jobs.workers import beat; "
            "beat(Database(sys.argv[1]), 'killed', kinds=['slow'], started_at=time.time(), "
            "now=time.time(), job=None)")
    proc = subprocess.run([sys.executable, "-c", code, str(db.root)], check=True, timeout=60)
    assert proc.returncode == 0
    killed = next(w for w in list_workers(db) if w.id == "killed")
    assert not killed.alive and time.time() - killed.beat_at < 12.0


def test_a_launched_worker_beats_and_one_killed_is_gone_at_once(tmp_path: Path,
                                                                db: Database) -> None:
    code = ("import sys, time; from engine.store import Database; "
            "from engine.jobs import Worker, JobKind; "
            "w = Worker(Database(sys.argv[sys.argv.index('--home') + 1] + '/store'), "
            "{'slow': JobKind('slow', print)}, beat_interval=0.2); w.run()")
    started = launch_worker(db, [sys.executable, "-c", code], tmp_path)
    assert started.state == "starting" and Path(started.log).parent == tmp_path / "logs"
    _until("its beat", lambda: any(w.alive and w.pid == started.pid
                                   for w in list_workers(db)), timeout=60.0)
    assert [la.state for la in recent_launches(db)] == ["running"]
    request_stop(db, str(started.pid))                 # a graceful stop: not "died"
    _until("the stop", lambda: recent_launches(db)[0].state == "stopped")
    assert worker_line(db) == NO_WORKER
    again = launch_worker(db, [sys.executable, "-c", code], tmp_path)
    _until("its beat", lambda: any(w.alive and w.pid == again.pid
                                   for w in list_workers(db)), timeout=60.0)
    os.kill(again.pid, signal.SIGKILL)
    _until("the kill to be seen", lambda: not any(w.alive for w in list_workers(db)),
           timeout=5.0)                              # at once, not after STALE_AFTER
    assert worker_line(db).startswith(NO_WORKER)
    assert [la.state for la in recent_launches(db)] == ["died", "stopped"]


def test_a_launch_that_dies_at_start_says_why(tmp_path: Path, db: Database) -> None:
    code = "import sys; print('error: no such workspace', file=sys.stderr); sys.exit(2)"
    started = launch_worker(db, [sys.executable, "-c", code], tmp_path)
    _until("its end", lambda: recent_launches(db)[0].state == "died")
    [launch] = recent_launches(db)
    assert (launch.pid, launch.reason) == (started.pid, "error: no such workspace")
    assert worker_line(db) == (f"{NO_WORKER} (the one started at pid {started.pid} died: "
                               "error: no such workspace)")
