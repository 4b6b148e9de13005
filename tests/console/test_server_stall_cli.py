"""Regression of issue 16 §1 over the real CLI: `cell server start --rate 20`, `cell run
headlight_x07 --autonomy full`, SIGSTOP of the server for longer than its stall limit mid-run,
SIGCONT.

Before the fix the run hung, then every request got the answer to an earlier one and the run
process died with its journal cut short (the run then listed as ``interrupted`` while it still
lived), ``cell server status`` said no server ran and ``cell run`` said the cell was in use by
it. Now: while the server is stopped every command says it is *stalled*; the run ends
``failed`` with the stall as its reason once the stall limit passes (its journal ends in
``run_ended``); the server safe-stops the cell when it resumes (a controller that stopped
answering is not trusted to go on with the motion it was commanded) and the next run finishes.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from console.cell_server import stop_server
from engine.remote import read_info
from engine.remote.info import process_state

CELL = Path(sys.executable).with_name("cell")
#: The server's stall limit in this test [s] (the default is 15; arm.play of an AL-DMP can
#: take a few seconds on a loaded machine, which must not count as a stall).
LIMIT = 5.0


def _cell(home: Path, *args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(CELL), *args, "--home", str(home)], capture_output=True,
                          text=True, timeout=timeout, stdin=subprocess.DEVNULL)


def _runs(home: Path) -> list[dict[str, object]]:
    done = _cell(home, "runs", "ls", "--json")
    assert done.returncode == 0, done.stderr
    runs: list[dict[str, object]] = json.loads(done.stdout)["runs"]
    return runs


def _until(what: str, check: object, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if check():  # type: ignore[operator]
            return
        time.sleep(0.1)
    raise AssertionError(f"{what}: not within {timeout} s")


@pytest.fixture
def home(tmp_path: Path) -> Iterator[Path]:
    ws = tmp_path / "ws"
    assert _cell(ws, "init").returncode == 0
    yield ws
    info = read_info(ws)
    if info is not None:
        os.kill(info.pid, signal.SIGCONT)
        try:
            stop_server(ws)
        except Exception:
            os.kill(info.pid, signal.SIGKILL)


@pytest.mark.slow
def test_a_run_on_a_stalled_server_ends_with_the_stall_and_the_next_run_finishes(
        home: Path) -> None:
    started = _cell(home, "server", "start", "--rate", "20", "--stall-limit", str(LIMIT))
    assert started.returncode == 0, started.stderr
    info = read_info(home)
    assert info is not None and info.stall_limit == LIMIT
    run = subprocess.Popen([str(CELL), "run", "headlight_x07", "--autonomy", "full",
                            "--operator", "none", "--home", str(home)],
                           stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE, text=True)
    try:
        _until("the run moved through a few states",
               lambda: any(r["status"] == "running" and r.get("last_state") not in ("", None,
                                                                                    "fixture")
                           for r in _runs(home)), 120.0)
        os.kill(info.pid, signal.SIGSTOP)
        stopped_at = time.monotonic()

        # while the server is stopped, every front end says it is stalled: the run (its
        # heartbeat goes on: never listed as interrupted) ...
        def noted() -> bool:
            runs = _runs(home)
            assert all(r["status"] != "interrupted" for r in runs), runs
            return any(r["status"] == "running" and "cell server stalled" in str(r["note"])
                       for r in runs)
        _until("runs ls notes the stalled cell server", noted, LIMIT)
        table = _cell(home, "runs", "ls").stdout          # (a narrow table wraps the note)
        assert "stalled" in table or "failed" in table, table  # unless the run ended since
        # ... the server ...
        status = _cell(home, "server", "status", "--json")
        assert status.returncode == 0, status.stderr
        st = json.loads(status.stdout)
        assert st["running"] and st["stalled"] and st["process"] == "stopped", st
        assert f"kill -CONT {info.pid}" in st["reason"]
        line = _cell(home, "server", "status").stdout.strip()
        assert line.startswith("stalled:") and "\n" not in line
        # ... and a new run
        second = _cell(home, "run", "headlight_x07", "--autonomy", "full", "--operator", "none")
        assert second.returncode == 5, second.stderr           # busy: try again later
        assert "stalled" in second.stderr and "in use by" not in second.stderr
        assert len(second.stderr.strip().splitlines()) == 1

        # the run ends at its time limit, with the stall as its reason
        out, err = run.communicate(timeout=60)
        ended_after = time.monotonic() - stopped_at
        assert run.returncode != 0
        assert "Traceback" not in err and "TypeError" not in out + err
        last = err.strip().splitlines()[-1]          # the progress lines go to stderr too
        assert last.startswith("error: run ") and "stalled" in last, err
        assert ended_after < LIMIT + 20.0                # at its time limit, not minutes later
    finally:
        os.kill(info.pid, signal.SIGCONT)
        if run.poll() is None:
            run.kill()
            run.wait(timeout=10)

    [failed] = _runs(home)
    assert failed["status"] == "failed" and "stalled" in str(failed["error"]), failed
    shown = _cell(home, "runs", "show", str(failed["run"]), "--json")
    assert shown.returncode == 0, shown.stderr
    journal = json.loads(shown.stdout)["journal"]
    assert journal[-1]["kind"] == "run_ended" and journal[-1]["status"] == "failed"
    assert "stalled" in journal[-1]["error"]
    assert not any("TypeError" in str(e) for e in journal)

    # the server noticed the stall and safe-stopped the cell when it resumed
    def safe_stopped() -> bool:
        st = json.loads(_cell(home, "server", "status", "--json").stdout)
        return bool(st["running"] and not st["stalled"] and st["stall_safe_stops"] == 1)
    _until("the server reports the stall it resumed from", safe_stopped, 30.0)
    st = json.loads(_cell(home, "server", "status", "--json").stdout)
    assert st["last_stall"] >= LIMIT and st["sessions"] == 1, st     # the status itself
    assert "(the cell was safe-stopped)" in _cell(home, "server", "status").stdout

    # and the cell is usable: the next run finishes on the same server
    again = _cell(home, "run", "headlight_x07", "--autonomy", "full", "--operator", "none",
                  "--json")
    assert again.returncode == 0, again.stderr[-3000:] + again.stdout[-3000:]
    result = json.loads(again.stdout)
    assert (result["status"], result["outcome"]) == ("finished", "finished"), result
    assert read_info(home) is not None and read_info(home).pid == info.pid  # type: ignore[union-attr]

    # a stalled server can be stopped: it resumes only to stop (cell safe-stopped, state saved)
    os.kill(info.pid, signal.SIGSTOP)
    stopped = _cell(home, "server", "stop", timeout=60)
    assert stopped.returncode == 0, stopped.stderr
    assert stopped.stdout.strip() == f"cell server pid {info.pid} stopped"
    assert read_info(home) is None
    _until("the server process ended", lambda: process_state(info.pid) == "gone", 10.0)
