"""The reconfiguration operations (``cell init``, ``cell sim ...``) on the engine's fake cell: a
cell with the ports and none of the simulation's capabilities gets the program's checks and
the state checks, and a clear refusal where a capability is required. The simulated cell's
capabilities are tested in ``tests/sim/test_sim_cell_programs.py`` and end to end through the
command line in ``tests/sim/test_sim_cell_cli.py``."""

from __future__ import annotations

import itertools
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from engine.capabilities import MotionTelemetry
from engine.errors import BadInput
from engine.fake import default_fake_cell
from engine.operations import reconfigure
from engine.store import SkillStore
from engine.workspace import open_workspace


def _wall() -> Any:
    """A wall clock that ticks 0.5 s per reading (the real-time factor is then exact)."""
    ticks = itertools.count()
    return lambda: 0.5 * next(ticks)


def _names(data: dict[str, Any]) -> list[str]:
    return [c["name"] for c in data["checks"]]


def test_status_checks_every_hexapod_and_the_rail() -> None:
    data = reconfigure.cell_status(default_fake_cell())
    assert _names(data) == ["H1: limit margin", "H2: limit margin", "rail end-stop clearance"]
    rail = data["checks"][-1]
    assert rail["value"] == pytest.approx(0.3) and rail["ok"]      # 0.3 m from 0 in [0, 0.8]
    assert data["status"]["rail"]["position"] == pytest.approx(0.3)
    json.dumps(data)                                                # plain JSON for --json


def test_move_rail_without_a_recorder_has_no_torque_check(tmp_path: Path) -> None:
    cell = default_fake_cell()
    drawn: list[MotionTelemetry] = []
    plot = tmp_path / "tau.png"
    data = reconfigure.move_rail(cell, 0.5, plot=plot,
                                 plotter=lambda tel, path: drawn.append(tel), wall=_wall())
    assert data["report"]["ok"] and cell.rail.state().position == pytest.approx(0.5, abs=1e-3)
    names = _names(data)
    assert "rail position error" in names and names[-1] == "rail end-stop clearance"
    assert not any(n.startswith("peak joint torque") for n in names)
    assert drawn == [] and data["plot"] == str(plot)               # nothing recorded to draw
    assert data["wall_seconds"] == 0.5
    assert data["real_time_factor"] == pytest.approx(data["sim_seconds"] / 0.5)
    assert all(c["ok"] for c in data["checks"])


def test_turn_table_without_a_reach_checker_runs_the_program() -> None:
    cell = default_fake_cell()
    data = reconfigure.turn_table(cell, 2, wall=_wall())
    assert data["report"]["ok"] and cell.table.state().index == 2
    assert not any("out of reach" in n for n in _names(data))
    with pytest.raises(BadInput, match="index 7 does not exist"):
        reconfigure.turn_table(cell, 7)


def test_capabilities_a_command_needs_are_refused_by_name(tmp_path: Path) -> None:
    cell = default_fake_cell()
    with pytest.raises(BadInput, match="can draw itself, got FakeCell"):
        reconfigure.render(cell, tmp_path / "cell.png", 32, 24)


def test_torque_check_names_the_joint_nearest_its_limit() -> None:
    limit = np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0])
    tau = np.zeros((3, 7))
    tau[1, 1] = -80.0           # 92 % of joint 2's limit
    tau[2, 5] = 11.5            # 96 % of joint 6's: the nearest
    tel = MotionTelemetry(t=np.arange(3.0), tau=tau, tau_limit=limit, rail=np.zeros(3),
                          table=np.zeros(3))
    (check,) = reconfigure.torque_checks(tel)
    assert check.name == "peak joint torque (joint 6) during dynamics"
    assert (check.value, check.limit) == (11.5, 12.0) and check.margin == pytest.approx(0.5)
    empty = MotionTelemetry(t=np.zeros(0), tau=np.zeros((0, 7)), tau_limit=limit,
                            rail=np.zeros(0), table=np.zeros(0))
    assert reconfigure.torque_checks(empty) == [] and reconfigure.torque_checks(None) == []


def test_set_up_installs_the_examples_on_the_cell(tmp_path: Path) -> None:
    ws = open_workspace(tmp_path / "ws")
    saved: list[object] = []
    data = reconfigure.set_up(ws, SkillStore(ws.store_dir), default_fake_cell,
                              save=saved.append, wall=_wall())
    assert data["build_ms"] == 500.0
    assert _names(data) == ["hexapod min margin", "rail position in range"]
    assert all(c["ok"] for c in data["checks"])
    assert saved == []                          # the fake cell has no state to save
    assert data["examples"]["skills"] and data["examples"]["behaviours"]
    assert (ws.behaviours_dir / "headlight_x82.yaml").is_file()
