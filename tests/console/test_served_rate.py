"""Run@Rate through the cell server (issue 15) over the real CLI: `cell server start`, then
`cell run headlight_x07 --seed N` in client processes, the real PyBullet cell in the server's.

Before, a served cell ignored the run's seed (its tolerances were drawn once, when the server
started: every run measured the same) and measured with the ideal station (the flange height
above the datum). Now the seed reaches the served cell and its station measures the assembly:
the same seed gives the same journalled KPI values bit for bit, another seed others, the same
as the cell in the command's own process; a seeded run while another run moves the cell is
refused before it draws (the other run's housing stays where its seed put it).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from console.cell_server import stop_server
from engine.behaviours import control
from engine.remote import read_info
from engine.store import Database, SkillStore
from engine.workspace import Workspace

pytest.importorskip("sim.cell")

CELL = Path(sys.executable).with_name("cell")
#: Executor period of the runs [s of cell time] (5x the default: the same KPIs, faster).
TICK = "0.05"
HEIGHTS = ("heat_shield_height", "screw_height")


def _cell(home: Path, *args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(CELL), *args, "--home", str(home)], capture_output=True,
                          text=True, timeout=timeout, stdin=subprocess.DEVNULL)


def _run_args(seed: int) -> tuple[str, ...]:
    return ("run", "headlight_x07", "--autonomy", "full", "--seed", str(seed), "--tick", TICK,
            "--json")


def _start(home: Path) -> None:
    started = _cell(home, "server", "start", "--mode", "lockstep", "--json")
    assert started.returncode == 0, started.stderr


def _stop(home: Path) -> None:
    info = read_info(home)
    if info is None:
        return
    try:
        stop_server(home)
    except Exception:
        os.kill(info.pid, signal.SIGKILL)


@pytest.fixture(scope="module")
def home(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """A workspace whose simulated cell one lockstep server serves (the whole module)."""
    ws = tmp_path_factory.mktemp("served_rate") / "ws"
    init = _cell(ws, "init", "--json")
    assert init.returncode == 0, init.stderr
    _start(ws)
    yield ws
    _stop(ws)        # never leave a server behind


def _journal(home: Path, run: str) -> list[dict[str, Any]]:
    shown = _cell(home, "runs", "show", run, "--json")
    assert shown.returncode == 0, shown.stderr
    journal: list[dict[str, Any]] = json.loads(shown.stdout)["journal"]
    return journal


def _kpis(home: Path, done: subprocess.CompletedProcess[str], seed: int
          ) -> dict[str, float]:
    """The journalled KPI values of a finished run (checked to be seeded with ``seed``)."""
    assert done.returncode == 0, done.stderr
    doc = json.loads(done.stdout)
    assert (doc["status"], doc["outcome"]) == ("finished", "finished"), doc
    journal = _journal(home, doc["run"])
    assert [e["seed"] for e in journal if e["kind"] == "run_started"] == [seed]
    kpis = {e["name"]: float(e["value"]) for e in journal if e["kind"] == "kpi"}
    assert set(HEIGHTS) <= set(kpis), kpis
    return kpis


@dataclass(frozen=True)
class Served:
    """What the runs on the one server measured and said."""

    kpis: dict[str, dict[str, float]]        # "7", "8", "7 again": name -> value
    refusal: dict[str, Any]                  # the JSON error of the seeded run refused


def _run_beside(home: Path, db: Database, seed: int, other: int
                ) -> tuple[subprocess.CompletedProcess[str], subprocess.CompletedProcess[str]]:
    """Run ``seed``; once it holds the cell, try a run of seed ``other`` beside it."""
    first = subprocess.Popen([str(CELL), *_run_args(seed), "--home", str(home)],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             stdin=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while not any(d.get("status") == "running" and not d["stale"]
                      for d in control.live_status(db)):
            assert first.poll() is None and time.monotonic() < deadline, "no run started"
            time.sleep(0.05)
        second = _cell(home, *_run_args(other))
        out, err = first.communicate(timeout=300)
    finally:
        if first.poll() is None:
            first.kill()
            first.wait()
    return subprocess.CompletedProcess(first.args, first.returncode, out, err), second


@pytest.fixture(scope="module")
def served(home: Path) -> Served:
    """Seed 7, seed 8, then seed 7 again while a run of seed 9 tries to start beside it."""
    kpis: dict[str, dict[str, float]] = {}
    for seed in (7, 8):
        done = _cell(home, *_run_args(seed))
        assert "cell server" in done.stderr                  # it went through the server
        assert "draws no tolerances" not in done.stderr       # the seed is applied now
        kpis[str(seed)] = _kpis(home, done, seed)
    again, beside = _run_beside(home, SkillStore(Workspace(home).store_dir).db, 7, 9)
    kpis["7 again"] = _kpis(home, again, 7)
    assert beside.returncode == 5, beside.stderr
    return Served(kpis, json.loads(beside.stderr.strip().splitlines()[-1]))


def test_the_same_seed_through_the_server_measures_the_same_bit_for_bit(served: Served
                                                                         ) -> None:
    assert served.kpis["7 again"] == served.kpis["7"]        # every KPI, exactly
    for name in HEIGHTS:
        assert served.kpis["8"][name] != served.kpis["7"][name], name


def test_the_served_station_measures_the_assembly_not_the_flange(served: Served) -> None:
    # the ideal station (the flange above the datum) reads the nominal geometry, 11.000 mm and
    # 22.300 mm, whatever the seed; the station reads what the run's tolerances made
    for label in ("7", "8"):
        kpis = served.kpis[label]
        assert abs(kpis["heat_shield_height"] - 11.0) > 1e-3, kpis
        assert 10.5 < kpis["heat_shield_height"] < 11.5
        assert abs(kpis["screw_height"] - 22.3) > 1e-3, kpis


def test_a_seeded_run_while_another_moves_the_cell_is_refused_before_it_draws(
        served: Served) -> None:
    refusal = served.refusal
    assert refusal["kind"] == "busy" and "\n" not in refusal["error"]
    assert refusal["error"].startswith("cell busy: run R"), refusal
    assert "`cell runs abort R" in refusal["error"]
    # the run beside which it was refused measured what its seed gives: its housing stayed
    assert served.kpis["7 again"] == served.kpis["7"]


def test_served_and_in_process_runs_of_one_seed_measure_the_same(
        home: Path, served: Served) -> None:
    _stop(home)
    try:
        done = _cell(home, *_run_args(7))
        assert "cell server" not in done.stderr          # the command's own cell this time
        assert _kpis(home, done, 7) == served.kpis["7"]
    finally:
        _start(home)
