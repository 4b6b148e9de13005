"""Accepting a layout while a cell server runs (issue 13): the server builds the cell on it at
once when the cell is idle, else when the current run ends, and the accept says which; with no
server it says the cell is built on it at the next start. ``cell.yaml`` keeps its bytes.

Real parts: a detached cell server process with its PyBullet cell, the job queue (a job
finished through its API stands in for a worker), the run lock (taken through the store's
run-control API, as a run takes it), and ``cell layout accept`` as a process."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from console.cell_server import start_server, stop_server
from engine.behaviours import control
from engine.jobs import JobQueue
from engine.operations.layouts import accept_and_apply, applied
from engine.remote import RemoteCell, read_info
from engine.store import SkillStore
from sim.cell.config import default_config_dict, parse_config
from sim.cell.persistence import CellFiles
from sim.layout.optimise import optimise
from sim.layout.problem import problem_from_dict

CELL = Path(sys.executable).with_name("cell")


@pytest.fixture(scope="module")
def other_layout() -> dict[str, Any]:
    """A valid layout of the default cell's problem with other bases than the shipped one."""
    cfg = parse_config(default_config_dict())
    d = yaml.safe_load(cfg.problem_path.read_text(encoding="utf-8"))
    d["constraints"].pop("collisions", None)
    solution = optimise(problem_from_dict(d, source=cfg.problem_path), starts=2, seed=7)
    assert solution.valid
    out: dict[str, Any] = solution.to_dict()
    return out


@pytest.fixture
def home(tmp_path: Path) -> Iterator[Path]:
    ws = tmp_path / "ws"
    ws.mkdir()
    CellFiles(ws).install_default()
    yield ws
    info = read_info(ws)
    if info is not None:          # never leave a server behind
        try:
            stop_server(ws)
        except Exception:
            os.kill(info.pid, signal.SIGKILL)


def _job(store: SkillStore, layout: dict[str, Any]) -> str:
    queue = JobQueue(store.db)
    job = queue.submit("layout", {"problem": {}}, label="other.yaml")
    claim = queue.pick("test-worker")
    assert claim is not None
    queue.finish(claim, "succeeded", result=layout)
    return job.id


def _legs(remote: RemoteCell) -> dict[str, np.ndarray]:
    return {n: np.asarray(h.state().leg_lengths) for n, h in remote.hexapods.items()}


def _moved(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> float:
    return max(float(np.abs(a[n] - b[n]).max()) for n in a)


def _until(what: str, ok: Callable[[], bool], timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while not ok():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.1)


def test_accept_rebuilds_the_idle_served_cell_at_once(home: Path,
                                                      other_layout: dict[str, Any]) -> None:
    yaml_bytes = (home / "cell.yaml").read_bytes()
    remote = start_server(home, rate=10.0)
    try:
        before = _legs(remote)
        store = SkillStore(home / "store")
        job = _job(store, other_layout)
        done = subprocess.run([str(CELL), "layout", "accept", job, "--home", str(home)],
                              capture_output=True, text=True, timeout=120,
                              stdin=subprocess.DEVNULL)
        assert done.returncode == 0, done.stderr
        assert "accepted as version 1" in done.stdout
        assert "built the cell on it now (the cell was idle)" in done.stdout
        # the same client connection now reads the rebuilt cell
        assert _moved(_legs(remote), before) > 1e-3, "the hexapods did not move"
        assert all(h.state().brakes_engaged for h in remote.hexapods.values())
        [rec] = applied(store.db)
        assert (rec.version, rec.state, rec.pid) == (1, "applied", read_info(home).pid)  # type: ignore[union-attr]
    finally:
        remote.close()
    assert (home / "cell.yaml").read_bytes() == yaml_bytes


def test_accept_during_a_run_applies_it_when_the_run_ends(home: Path,
                                                          other_layout: dict[str, Any]) -> None:
    yaml_bytes = (home / "cell.yaml").read_bytes()
    remote = start_server(home, rate=10.0)
    store = SkillStore(home / "store")
    try:
        before = _legs(remote)
        run = control.new_run_id()
        control.acquire(store.db, remote.name, run, "headlight_x82", {}, lease=60.0)
        done = accept_and_apply(store, home, _job(store, other_layout))
        assert done.when == "after_run", done.message
        assert f"the cell is busy (run {run})" in done.message
        assert "applies it as soon as that ends" in done.message
        time.sleep(1.5)                                  # nothing changes while it runs
        assert _moved(_legs(remote), before) < 1e-9
        control.release(store.db, remote.name, run, {"status": "finished"})
        _until("the layout after the run", lambda: _moved(_legs(remote), before) > 1e-3)
        _until("the server's record", lambda: applied(store.db)[0].state == "applied")
        assert applied(store.db)[0].version == 1
    finally:
        remote.close()
    assert (home / "cell.yaml").read_bytes() == yaml_bytes


def test_accept_without_a_server_says_the_next_start_builds_on_it(
        home: Path, other_layout: dict[str, Any]) -> None:
    yaml_bytes = (home / "cell.yaml").read_bytes()
    store = SkillStore(home / "store")
    done = accept_and_apply(store, home, _job(store, other_layout), wait=1.0)
    assert done.when == "next_start"
    assert done.message.endswith("no cell server runs, so the cell is built on it when it "
                                 "next starts (the console or `cell server start`)")
    assert done.layout.version == 1
    assert (home / "cell.yaml").read_bytes() == yaml_bytes
