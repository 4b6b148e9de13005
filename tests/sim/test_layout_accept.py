"""The accepted layout builds the cell (sim.cell.config.with_solution): the two calls the cell
server makes -- read the store's accepted layout (engine.operations.layouts.accepted), build
the cell config with it -- place the hexapods as that layout says; cell.yaml stays untouched."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from engine.errors import BadInput
from engine.operations.layouts import accept, accepted
from engine.store import SkillStore
from sim.cell import make_sim_cell
from sim.cell.config import CellConfig, default_config_dict, parse_config, with_solution
from sim.hexapod import leg_lengths
from sim.layout.optimise import optimise
from sim.layout.problem import LayoutProblem, load_problem, problem_from_dict
from sim.layout.solution import LayoutSolution
from sim.layout.verify import top_plates


@pytest.fixture(scope="module")
def cfg() -> CellConfig:
    return parse_config(default_config_dict())


@pytest.fixture(scope="module")
def other_layout(cfg: CellConfig) -> dict[str, Any]:
    """A valid layout of the cell's problem other than the shipped one: solved without the
    collision rows, from another seed."""
    d = yaml.safe_load(cfg.problem_path.read_text(encoding="utf-8"))
    d["constraints"].pop("collisions", None)
    problem = problem_from_dict(d, source=cfg.problem_path)
    solution = optimise(problem, starts=2, seed=7)
    assert solution.valid
    out: dict[str, Any] = solution.to_dict()
    return out


def _legs(problem: LayoutProblem, solution: LayoutSolution, workpiece: str) -> np.ndarray:
    j = solution.workpiece_names.index(workpiece)
    tops = top_plates(problem, solution.bases, solution.workpieces, solution.theta)
    return np.array([leg_lengths(h.geometry, tops[j, i]) for i, h in enumerate(problem.hexapods)])


def test_the_accepted_layout_places_the_hexapods(tmp_path: Path, cfg: CellConfig,
                                                 other_layout: dict[str, Any]) -> None:
    store = SkillStore(tmp_path / "store")
    accept(store, other_layout, job="j-test", kind="layout")
    found = accepted(store)
    assert found is not None
    version, solution = found
    placed = with_solution(cfg, solution, tmp_path / "layouts")
    assert version == 1 and placed.solution_path.parent == tmp_path / "layouts"
    assert placed.solution_path != cfg.solution_path and cfg.section("hexapods")["solution"] \
        == "builtin"                                   # the given config is unchanged
    assert placed.section("hexapods")["solution"] == str(placed.solution_path)
    assert parse_config(placed.to_dict()).solution_path == placed.solution_path
    problem = load_problem(cfg.problem_path)
    layout = LayoutSolution.from_dict(other_layout)
    expected = _legs(problem, layout, "X07")
    shipped = _legs(problem, LayoutSolution.from_dict(json.loads(
        cfg.solution_path.read_text(encoding="utf-8"))), "X07")
    assert np.abs(expected - shipped).max() > 1e-3   # a layout of its own
    with make_sim_cell(placed) as cell:
        got = np.array([cell.hexapods[h.name].state().leg_lengths for h in problem.hexapods])
    np.testing.assert_allclose(got, expected, atol=1e-4)
    again = with_solution(cfg, solution, tmp_path / "layouts")
    assert again.solution_path == placed.solution_path   # the same layout, the same file
    assert len(list((tmp_path / "layouts").iterdir())) == 1


def test_a_layout_of_another_problem_is_refused(tmp_path: Path, cfg: CellConfig,
                                                other_layout: dict[str, Any]) -> None:
    renamed = {**other_layout, "hexapods": [{**h, "name": f"X{h['name']}"}
                                            for h in other_layout["hexapods"]]}
    with pytest.raises(BadInput, match=r"hexapods.solution: the layout places hexapods"):
        with_solution(cfg, renamed, tmp_path)
    other_workpiece = parse_config({**default_config_dict(),
                                    "hexapods": {**default_config_dict()["hexapods"],
                                                 "workpiece": "X99"}})
    with pytest.raises(BadInput, match="hexapods.workpiece"):
        with_solution(other_workpiece, other_layout, tmp_path)
    with pytest.raises(BadInput, match="expected a layout solution"):
        with_solution(cfg, {"status": "optimal"}, tmp_path)
    assert not any(tmp_path.iterdir())                 # nothing written for a refused layout
