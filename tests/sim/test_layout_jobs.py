"""Layout runs as jobs (sim.layout.jobs): parameters checked at submit, the job functions'
callbacks, summaries; and the check's exact FCL verification of collision problems (3.22)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import yaml

from engine.errors import BadInput
from sim.layout.check import check_solution
from sim.layout.examples_headlights import headlights_yaml
from sim.layout.jobs import (
    batch_params,
    layout_params,
    multistart_job,
    multistart_params,
    optimise_job,
    solution_json,
    summarise_layout,
    task_line,
)
from sim.layout.modular import modular_problem
from sim.layout.optimise import optimise
from sim.layout.problem import load_problem, problem_from_dict, problem_to_yaml
from sim.layout.solution import LayoutSolution
from sim.layout.tasks import serial_map


def _modular(tmp_path: Path, name: str = "p.yaml", m: int = 2) -> Path:
    path = tmp_path / name
    path.write_text(problem_to_yaml(modular_problem(m, 3, seed=0, bases="planar")))
    return path


def test_layout_params_store_the_problem_and_resolve_the_starts(tmp_path: Path) -> None:
    path = _modular(tmp_path)
    params, label = layout_params(path)
    assert label == "p.yaml" and params["source"] == str(path.absolute())
    assert params["problem"] == yaml.safe_load(path.read_text())
    assert params["starts"] == load_problem(path).starts and params["seed"] is None
    assert layout_params(path, starts=3, seed=2)[0]["starts"] == 3
    for bad, words in ((lambda: layout_params(tmp_path / "missing.yaml"), "not a usable"),
                       (lambda: layout_params(path, starts=0), "--starts >= 1"),
                       (lambda: multistart_params(path, seed=-1), "--seed >= 0"),
                       (lambda: multistart_params(path, workers=0), "--workers >= 1"),
                       (lambda: batch_params([]), "at least one PROBLEM")):
        with pytest.raises(BadInput, match=words):
            bad()
    collisions = tmp_path / "headlights.yaml"
    collisions.write_text(headlights_yaml(collisions=True))
    with pytest.raises(BadInput, match="collision constraints"):
        multistart_params(collisions)
    ms, _ = multistart_params(path, starts=2, cluster="", workers=1)
    assert ms["cluster"] is None and ms["workers"] == 1 and ms["starts"] == 2
    names = [_modular(tmp_path, f"problem-with-a-long-name-{k}.yaml", 1) for k in range(3)]
    batch, label = batch_params(names, starts=1)
    assert [p["starts"] for p in batch["problems"]] == [1, 1, 1]
    assert len(label) == 80 and label.startswith("3 problems: problem-with") \
        and label.endswith("\u2026")


def test_optimise_job_reports_every_iteration_and_stops_when_told(tmp_path: Path) -> None:
    params, _ = layout_params(_modular(tmp_path), starts=2, seed=1)
    messages: list[str] = []
    calls: list[tuple[int, float, float]] = []

    def keep_going(iteration: int, objective: float, violation: float) -> bool:
        calls.append((iteration, objective, violation))
        return False

    result = optimise_job(params, progress=messages.append, on_iteration=keep_going)
    serial = optimise(problem_from_dict(params["problem"]), starts=2, seed=1)
    assert result["objective"] == serial.objective
    assert messages[0] == "layout: 2 workpieces x 3 hexapods, 2 start(s)"
    assert any(m.startswith("start 2/2") for m in messages)
    assert sum(it == 0 for it, _, _ in calls) == 2           # iteration 0 begins each start
    assert len(calls) == sum(s["iterations"] + 1 for s in serial.starts)
    assert summarise_layout(result) == {"status": "optimal", "valid": True,
                                        "objective": serial.objective,
                                        "iterations": serial.iterations,
                                        "max_violation": serial.max_violation}

    stopped = optimise_job(params, progress=messages.append,
                           on_iteration=lambda it, f, v: True)
    assert stopped["status"] != "optimal"
    assert {s["status"] for s in stopped["starts"]} == {"User_Requested_Stop"}
    assert not summarise_layout(stopped)["valid"]


def test_multistart_job_carries_the_best_start_as_a_solution(tmp_path: Path) -> None:
    params, _ = multistart_params(_modular(tmp_path), starts=3, seed=3)
    said: list[str] = []
    out = multistart_job(params, serial_map, said.append)
    assert said == ["layout multi-start: 3 starts"]
    solution = LayoutSolution.from_dict(out["solution"])
    assert solution.valid and solution.objective == pytest.approx(out["objective"], rel=1e-12)
    assert task_line(out["runs"][0]) == (out["runs"][0]["objective"],
                                         out["runs"][0]["status"])
    assert LayoutSolution.from_dict(yaml.safe_load(solution_json(out["solution"]))).objective \
        == solution.objective
    with pytest.raises(BadInput, match="not a layout solution"):
        solution_json({"error": "worker died"})


def test_check_verifies_collision_problems_with_exact_distances(tmp_path: Path) -> None:
    """The headlights without collision rows put legs through the lenses (Fig. 4.12): the
    layout check of the problem with collision constraints (3.22) finds it; the shipped
    solution, solved with them, passes."""
    path = tmp_path / "headlights.yaml"
    path.write_text(headlights_yaml(collisions=True))
    problem = load_problem(path)
    plain = optimise(load_problem_without_collisions(path), starts=1, seed=0)
    report = check_solution(problem, plain)
    assert not report.valid and report.margins["collision"] < -0.001
    assert any("collision(s); closest:" in p for p in report.problems), report.problems
    assert report.max_violation == pytest.approx(-report.margins["collision"])
    plain_report = check_solution(load_problem_without_collisions(path), plain)
    assert plain_report.valid and "collision" not in plain_report.margins
    from importlib.resources import files

    shipped = LayoutSolution.from_dict(yaml.safe_load(
        (files("sim.cell") / "data" / "headlights_solution.json").read_text()))
    good = check_solution(problem, shipped)
    assert good.valid, good.problems
    assert good.margins["collision"] >= 0.0


def load_problem_without_collisions(path: Path) -> Any:
    d = yaml.safe_load(path.read_text())
    d["constraints"].pop("collisions")
    return problem_from_dict(d, source=path)
