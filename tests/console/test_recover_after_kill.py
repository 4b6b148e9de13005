"""SIGKILL of a run's process at random moments, then `cell recover`, then X82 and X07 to
``finished`` — real ``cell`` processes on a fresh workspace, the cell in a cell server (the
run is its client: killing it leaves the served cell wherever the run had it) and without
one (the simulation's state file)."""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from console.cell_server import stop_server
from engine.remote import connect, read_info

CELL = Path(sys.executable).with_name("cell")


def _cell(home: Path, *args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(CELL), *args, "--home", str(home)], capture_output=True,
                          text=True, timeout=timeout, stdin=subprocess.DEVNULL)


def _killed_run(home: Path, name: str, after: float) -> None:
    """Start ``cell run NAME`` and SIGKILL it ``after`` wall seconds after the served arm
    first moves (or after it starts, without a server)."""
    child = subprocess.Popen([str(CELL), "run", name, "--autonomy", "full", "--operator",
                              "none", "--home", str(home)], stdin=subprocess.DEVNULL,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    watcher = connect(home)
    if watcher is not None:
        try:
            deadline = time.monotonic() + 60.0
            while not watcher.arm.state().moving and time.monotonic() < deadline:
                time.sleep(0.02)
        finally:
            watcher.close()
    time.sleep(after)
    child.send_signal(signal.SIGKILL)
    child.wait(timeout=30)


def _finished(home: Path, name: str) -> None:
    done = _cell(home, "run", name, "--autonomy", "full", "--operator", "none", "--json")
    assert done.returncode == 0, (name, done.stderr[-2000:])
    result = json.loads(done.stdout)
    assert (result["status"], result["outcome"]) == ("finished", "finished"), result


@pytest.fixture
def home(tmp_path: Path) -> Iterator[Path]:
    ws = tmp_path / "ws"
    assert _cell(ws, "init").returncode == 0
    yield ws
    info = read_info(ws)
    if info is not None:
        try:
            stop_server(ws)
        except Exception:
            os.kill(info.pid, signal.SIGKILL)


@pytest.mark.slow
def test_sigkill_of_a_run_on_the_cell_server_then_recover(home: Path) -> None:
    started = _cell(home, "server", "start", "--rate", "40")
    assert started.returncode == 0, started.stderr
    cell_yaml = (home / "cell.yaml").read_bytes()
    rng = random.Random(7)
    unsafe = 0
    for name in ("headlight_x82", "headlight_x07"):
        _killed_run(home, name, rng.uniform(0.1, 3.0))
        dry = _cell(home, "recover", "--dry-run", "--json")
        assert dry.returncode == 0, dry.stderr
        found = json.loads(dry.stdout)
        if not found["safe"]:
            unsafe += 1
            refused = _cell(home, "recover")              # no terminal: asks for --yes
            assert refused.returncode == 2 and "--yes" in refused.stderr
        done = _cell(home, "recover", "--yes", "--json")
        assert done.returncode == 0, (found, done.stderr[-2000:])
        assert json.loads(done.stdout)["safe"] or found["safe"]
        again = json.loads(_cell(home, "recover", "--dry-run", "--json").stdout)
        assert again["safe"], again
        _finished(home, "headlight_x82")
        _finished(home, "headlight_x07")
    assert unsafe >= 1, "no kill left the cell in need of recovery: the test proves nothing"
    assert (home / "cell.yaml").read_bytes() == cell_yaml       # the operator's file is kept
    runs = _cell(home, "runs", "ls", "--json")
    statuses = [(r["behaviour"], r["status"]) for r in json.loads(runs.stdout)["runs"]]
    assert ("headlight_x82", "interrupted") in statuses or \
        any(b == "headlight_x82" and s != "finished" for b, s in statuses)
    assert ("recover", "finished") in statuses


@pytest.mark.slow
def test_sigkill_of_a_run_without_a_server_then_recover(home: Path) -> None:
    _killed_run(home, "headlight_x82", 4.0)
    done = _cell(home, "recover", "--yes")
    assert done.returncode == 0, done.stderr[-2000:]
    _finished(home, "headlight_x82")
    _finished(home, "headlight_x07")
