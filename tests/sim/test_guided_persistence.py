"""The guided state of the passive parts survives a restart of the simulated cell
(``sim_state.json``, :mod:`sim.cell.persistence`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from engine.ports import Cell
from engine.programs import approach, latch, withdraw
from engine.programs.moves import pose_distance
from sim.cell import SimCell
from sim.cell.persistence import CellFiles


def _latch(cell: Cell, kind: str) -> str:
    comp = next(c for c in cell.components() if c.kind == kind)
    approach(cell, comp.coupling, 0.08, f"approach {comp.name}")
    latch(cell, comp.name)
    return comp.name


def _restarted(files: CellFiles, cell: SimCell) -> SimCell:
    files.save_state(cell)
    cell.close()
    return files.build_cell()


def test_guided_rail_and_plate_survive_a_restart(tmp_path: Path) -> None:
    files = CellFiles(tmp_path)
    files.install_default()
    cell = files.build_cell()
    _latch(cell, "rail_anchor")
    cell.rail.release_brakes()
    cell.arm.set_gravity_compensation(True)
    x0 = cell.rail.state().position
    for _ in range(4):
        cell.arm.guide_cartesian([0.01, 0.0, 0.0, 0.0, 0.0, 0.0])
    cell.arm.set_gravity_compensation(False)
    cell.rail.engage_brakes()
    cell.tool_changer.unlock()
    withdraw(cell, 0.08)
    cell = _restarted(files, cell)
    assert cell.rail.state().position == pytest.approx(x0 + 0.04, abs=1e-3)
    assert cell.rail.state().brakes_engaged
    cell.close()


def test_a_part_left_released_mid_guiding_is_restored_latched_and_guidable(
        tmp_path: Path) -> None:
    files = CellFiles(tmp_path)
    files.install_default()
    cell = files.build_cell()
    name = _latch(cell, "hexapod")
    cell.hexapods[name].release_brakes()
    cell.arm.set_gravity_compensation(True)
    for _ in range(5):
        cell.arm.guide_cartesian([0.001, 0.0, 0.0, 0.0, 0.0, 0.0])
    top = cell.hexapods[name].state().top_pose
    cell = _restarted(files, cell)
    st = cell.hexapods[name].state()
    assert not st.brakes_engaged and cell.tool_changer.state().attached == name
    assert pose_distance(st.top_pose, top)[0] < 1e-4
    cell.arm.set_gravity_compensation(True)
    cell.arm.guide_cartesian([0.0, 0.002, 0.0, 0.0, 0.0, 0.0])
    moved = cell.hexapods[name].state().top_pose
    assert np.allclose(moved[:3] - top[:3], [0.0, 0.002, 0.0], atol=2e-4)
    cell.arm.set_gravity_compensation(False)
    cell.hexapods[name].engage_brakes()
    cell.close()
