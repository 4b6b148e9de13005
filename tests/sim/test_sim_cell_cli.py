"""``cell init`` and ``cell sim ...`` through subprocesses on a tmp workspace: each command is a
fresh process and the simulated state persists between them (sim_state.json)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest


def _cell(home: Path, *args: str) -> subprocess.CompletedProcess[str]:
    exe = Path(sys.executable).parent / "cell"
    return subprocess.run([str(exe), *args, "--home", str(home)],
                          capture_output=True, text=True, timeout=120, check=False)


def _json(home: Path, *args: str) -> dict[str, Any]:
    r = _cell(home, *args, "--json")
    assert r.returncode == 0, r.stderr
    data: dict[str, Any] = json.loads(r.stdout)
    return data


@pytest.fixture(scope="module")
def home(tmp_path_factory: pytest.TempPathFactory) -> Path:
    h = tmp_path_factory.mktemp("ws")
    data = _json(h, "init")
    assert data["written"] and (h / "cell.yaml").is_file() and (h / "sim_state.json").is_file()
    return h


def test_rail_then_status_persists(home: Path, tmp_path: Path) -> None:
    plot = tmp_path / "torques.png"
    data = _json(home, "sim", "rail", "--to", "0.3", "--plot", str(plot))
    assert data["report"]["ok"] and plot.stat().st_size > 1000
    assert all(c["ok"] for c in data["checks"])
    assert any(c["name"] == "rail position error" for c in data["checks"])
    text = _cell(home, "sim", "status")                  # a fresh process reads the state
    assert text.returncode == 0 and "position 0.30" in text.stdout and "check" in text.stdout


def test_table_hexapods_snapshot(home: Path, tmp_path: Path) -> None:
    far = _cell(home, "sim", "table", "--index", "1")
    assert far.returncode == 1 and "out of the arm's reach" in far.stderr
    assert _json(home, "sim", "rail", "--to", "0.55")["report"]["ok"]
    table = _json(home, "sim", "table", "--index", "1")
    assert table["status"]["table"]["index"] == 1
    plot = tmp_path / "legs.png"
    hexa = _json(home, "sim", "hexapods", "--to", "X82", "--plot", str(plot))
    assert hexa["report"]["ok"] and hexa["from"] == "X07" and plot.stat().st_size > 1000
    assert all(c["ok"] for c in hexa["checks"])
    assert hexa["status"]["workpiece"] == "X82"
    out = tmp_path / "cell.png"
    snap = _json(home, "sim", "snapshot", "--out", str(out))
    assert out.read_bytes()[:4] == b"\x89PNG" and snap["render_ms"] < 100.0


def test_bad_input_exit_codes(home: Path) -> None:
    r = _cell(home, "sim", "hexapods", "--to", "X99")
    assert r.returncode == 2 and "X99" in r.stderr


def test_sim_without_init_says_what_to_do(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()     # (a --home that does not exist is not found, exit 3)
    r = _cell(tmp_path / "empty", "sim", "status")
    assert r.returncode == 2 and "cell init" in r.stderr
