"""The workspace's cell is built with the operator's accepted layout (the composition wires
``engine.operations.layouts.accepted`` into ``sim.cell.persistence.CellFiles``): after
``accept``, the next cell stands on the accepted hexapod bases, ``cell.yaml`` is unchanged and
a state saved under the old layout keeps everything but the plates."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from console.composition.cells import open_cell, save_cell
from engine.operations.layouts import accept
from engine.store import SkillStore
from engine.workspace import Workspace
from sim.cell.config import default_config_dict, parse_config
from sim.cell.persistence import CellFiles
from sim.layout.optimise import optimise
from sim.layout.problem import problem_from_dict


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


def test_open_cell_stands_on_the_accepted_layout(tmp_path: Path,
                                                 other_layout: dict[str, Any]) -> None:
    ws = Workspace(tmp_path)
    files = CellFiles(tmp_path)
    files.install_default()
    yaml_before = files.config.read_text(encoding="utf-8")
    with open_cell(ws) as cell:
        shipped = cell.config.solution_path.name
        legs_before = {n: h.state().leg_lengths for n, h in cell.hexapods.items()}
        save_cell(cell, ws)
    assert files.load_state()["layout"] == shipped     # type: ignore[index]

    done = accept(SkillStore(ws.store_dir), other_layout)
    assert done.version == 1
    with open_cell(ws) as cell:
        assert cell.config.solution_path.parent == tmp_path / "layouts"
        moved = max(float(np.abs(h.state().leg_lengths - legs_before[n]).max())
                    for n, h in cell.hexapods.items())
        assert moved > 1e-3, "the hexapods still stand on the shipped bases"
        assert all(h.state().brakes_engaged for h in cell.hexapods.values())
        assert all(h.state().min_margin >= 0.0 for h in cell.hexapods.values())
        save_cell(cell, ws)
    assert files.load_state()["layout"] == cell.config.solution_path.name  # type: ignore[index]
    assert files.config.read_text(encoding="utf-8") == yaml_before
