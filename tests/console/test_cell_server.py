"""The cell server end to end: real ``cell`` processes, a real PyBullet cell in the server's
process, the console and runs as its clients."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from _tui_helpers import ready, run, until

from console.cell_server import start_server, stop_server
from console.composition.tui import build_app
from engine.remote import RemoteCell, connect, read_info

CELL = Path(sys.executable).with_name("cell")


def _cell(home: Path, *args: str, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(CELL), *args, "--home", str(home)], capture_output=True,
                          text=True, timeout=timeout, stdin=subprocess.DEVNULL)


@pytest.fixture
def home(tmp_path: Path) -> Iterator[Path]:
    ws = tmp_path / "ws"
    yield ws
    info = read_info(ws)
    if info is not None:          # never leave a server behind
        try:
            stop_server(ws)
        except Exception:
            os.kill(info.pid, signal.SIGKILL)


def test_a_run_moves_the_cell_the_server_owns(home: Path) -> None:
    started = _cell(home, "server", "start", "--rate", "25", "--json")
    assert started.returncode == 0, started.stderr
    st = json.loads(started.stdout)
    assert st["running"] and st["mode"] == "realtime" and st["rate"] == 25.0
    watcher = connect(home)
    assert watcher is not None
    try:
        rail0 = watcher.rail.state().position
        # a second owner of the simulated cell is refused, naming the server ...
        busy = _cell(home, "sim", "rail", "--to", "0.3")
        assert busy.returncode == 5 and "in use by the cell server" in busy.stderr
        # ... while reading it goes through the server: the live cell
        st = _cell(home, "sim", "status", "--json")
        assert st.returncode == 0, st.stderr
        assert json.loads(st.stdout)["status"]["time"] > 0.0
        shot = subprocess.run([str(CELL), "sim", "snapshot", "--out", "live.png", "--home",
                               str(home)], capture_output=True, text=True, timeout=120,
                              cwd=home.parent)
        assert shot.returncode == 0, shot.stderr
        assert (home.parent / "live.png").stat().st_size > 100
        # the run is a client: it moves the served cell, in the server's time
        t0 = watcher.clock.now()
        done = _cell(home, "run", "reposition_rail", "--operator", "none", "--json")
        assert done.returncode == 0, done.stderr
        assert "cell server" in done.stderr
        assert json.loads(done.stdout)["status"] == "finished"
        assert watcher.clock.now() - t0 > 30.0          # the whole round trip took cell time
        events = watcher.drain_events()
        assert any(e.device == "rail" for e in events), [e.kind for e in events][:20]
        assert watcher.rail.state().position == pytest.approx(rail0, abs=2e-3)
    finally:
        watcher.close()
    stopped = _cell(home, "server", "stop", "--json")
    assert stopped.returncode == 0 and json.loads(stopped.stdout)["stopped"]
    state = json.loads((home / "sim_state.json").read_text())
    assert state["time"] > 30.0                      # the server saved its cell at stop
    assert _cell(home, "sim", "status").returncode == 0   # the cell is free again


def test_a_killed_server_leaves_nothing_that_blocks_the_next(home: Path) -> None:
    remote = start_server(home, rate=10.0)
    remote.close()
    info = read_info(home)
    assert info is not None
    os.kill(info.pid, signal.SIGKILL)
    deadline = time.monotonic() + 10
    while connect(home) is not None and time.monotonic() < deadline:
        time.sleep(0.05)
    status = _cell(home, "server", "status", "--json")
    assert json.loads(status.stdout)["running"] is False and status.returncode == 3
    stop = _cell(home, "server", "stop")
    assert stop.returncode == 3 and stop.stderr == "error: no cell server runs for this " \
        "workspace\n"
    again = start_server(home, rate=10.0)       # stale socket and lock are taken over
    try:
        assert again.arm.state().q.shape == (7,)
        assert read_info(home).pid != info.pid  # type: ignore[union-attr]
    finally:
        again.close()


def test_the_console_is_a_client_and_leaves_the_server_running(home: Path) -> None:
    app = build_app(str(home), "sim", user="tester")
    seen: dict[str, object] = {}

    async def go() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            await until(pilot, lambda: app.driver is not None and app.snapshot is not None,
                        timeout=120, what="the served cell")
            await ready(pilot)
            assert isinstance(app.driver.cell, RemoteCell)   # type: ignore[union-attr]
            await pilot.press("1")                # switch 1: gravity compensation on
            await until(pilot, lambda: bool(app.snapshot and app.snapshot.gravity_compensation),
                        what="gravity compensation")
            q0 = app.snapshot.q.copy()            # type: ignore[union-attr]
            await pilot.press("right")            # guide joint 1 by one step
            await until(pilot, lambda: abs(app.snapshot.q[0] - q0[0]) > 1e-3,  # type: ignore[union-attr]
                        what="the guided joint")
            while True:                           # the step is spread over a few ticks
                q = app.snapshot.q.copy()         # type: ignore[union-attr]
                await pilot.pause(0.3)
                if np.allclose(app.snapshot.q, q, atol=1e-6):  # type: ignore[union-attr]
                    break
            seen["q"] = app.snapshot.q.copy()     # type: ignore[union-attr]

    run(go())
    # the simulation ran in the server process, not in this one; it is still up
    other = connect(home)
    assert other is not None
    try:
        st = other.arm.state()
        assert st.gravity_compensation
        np.testing.assert_allclose(st.q, seen["q"], atol=5e-3)
    finally:
        other.close()


def test_the_console_reconnects_when_the_server_goes_away(home: Path) -> None:
    app = build_app(str(home), "sim", user="tester")

    async def go() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            await until(pilot, lambda: app.driver is not None and app.snapshot is not None,
                        timeout=120, what="the served cell")
            first = read_info(home)
            stop_server(home)                   # someone stops it (or it crashed)
            await until(pilot, lambda: read_info(home) is not None
                        and read_info(home).pid != first.pid,  # type: ignore[union-attr]
                        timeout=120, what="a new server")
            await until(pilot, lambda: app.driver is not None and not app.driver.lost,
                        timeout=60, what="the console on the new server")
            t0 = app.snapshot.time                # type: ignore[union-attr]
            await until(pilot, lambda: app.snapshot.time > t0 + 0.2,  # type: ignore[union-attr]
                        timeout=30, what="cell time passing again")

    run(go())


def test_stop_removes_only_a_stale_server_file(tmp_path: Path) -> None:
    from engine.remote import ServerInfo, write_info

    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait(timeout=30)
    address = str(tmp_path / "nobody.sock")
    write_info(tmp_path, ServerInfo(dead.pid, address, "00" * 16, "realtime", 1.0, "x", 0.0))
    assert stop_server(tmp_path)["stopped"] is False
    assert read_info(tmp_path) is None                   # a dead server's file is removed
    # a live process whose socket does not answer (starting, or another's): its file is kept
    write_info(tmp_path, ServerInfo(os.getpid(), address, "00" * 16, "realtime", 1.0, "x", 0.0))
    assert stop_server(tmp_path)["stopped"] is False
    assert read_info(tmp_path) is not None
