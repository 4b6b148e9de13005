"""Multi-start over a task map (sim.layout.multistart): the same start points, the same best
start and the same objectives as the serial multi-start of `optimise`, whatever runs the tasks."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import pytest

from sim.layout.check import check_solution
from sim.layout.modular import modular_problem
from sim.layout.multistart import multistart, solution_from_multistart, solve_batch
from sim.layout.nlp import LayoutNLP, pack
from sim.layout.optimise import objective_and_margins, optimise
from sim.layout.problem import LayoutProblem, problem_to_dict
from sim.layout.start import start_points, thesis_guess
from sim.layout.tasks import Outcome, TaskOutcome, serial_map


@pytest.fixture(scope="module")
def problem() -> LayoutProblem:
    return modular_problem(2, 3, seed=0, bases="planar", min_base_distance=0.28)


@pytest.fixture(scope="module")
def doc(problem: LayoutProblem) -> dict[str, Any]:
    return {"problem": problem_to_dict(problem), "source": None}


def test_start_points_are_the_thesis_guess_then_seeded_perturbations(
        problem: LayoutProblem) -> None:
    points = start_points(problem, 4, seed=3)
    assert len(points) == 4 and all(p.shape == (problem_size(problem),) for p in points)
    np.testing.assert_array_equal(points[0], pack(*thesis_guess(problem)))
    again = start_points(problem, 4, seed=3)
    for a, b in zip(points, again, strict=True):
        np.testing.assert_array_equal(a, b)
    other = start_points(problem, 4, seed=4)
    np.testing.assert_array_equal(other[0], points[0])       # the guess has no randomness
    assert not np.allclose(other[1], points[1])
    # the first K points of K + 1 starts are the K points: one rng, drawn in order
    for a, b in zip(points, start_points(problem, 5, seed=3), strict=False):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match="starts >= 1"):
        start_points(problem, 0)


def problem_size(problem: LayoutProblem) -> int:
    n, m = problem.n_hexapods, problem.n_workpieces
    return 6 * (n + m) + m * n


def test_optimise_solves_exactly_these_start_points(problem: LayoutProblem) -> None:
    """Solving each start point on one programme reproduces `optimise`'s starts one by one."""
    nlp = LayoutNLP(problem)
    serial = optimise(problem, starts=3, seed=5, nlp=nlp)
    by_hand = [objective_and_margins(problem, nlp.solve(x0)["x"])[0]
               for x0 in start_points(problem, 3, seed=5)]
    assert by_hand == [s["objective"] for s in serial.starts]


def test_multistart_on_a_serial_map_equals_the_serial_multistart(
        problem: LayoutProblem, doc: dict[str, Any]) -> None:
    serial = optimise(problem, starts=4, seed=3)
    par = multistart(doc, starts=4, seed=3, map_fn=serial_map)
    assert par["status"] == "optimal" and par["starts"] == 4
    assert [r["objective"] for r in par["runs"]] == [s["objective"] for s in serial.starts]
    assert [r["status"] for r in par["runs"]] == [s["status"] for s in serial.starts]
    objectives = [r["objective"] for r in par["runs"]]
    assert par["best_start"] == objectives.index(min(objectives))
    assert par["objective"] == serial.objective
    assert all("x" not in r for r in par["runs"]) and len(par["x"]) == problem_size(problem)
    solution = solution_from_multistart(doc, par)
    assert solution is not None and solution.valid
    assert solution.objective == pytest.approx(serial.objective, rel=1e-12)
    np.testing.assert_allclose(solution.bases, serial.bases, atol=1e-9)
    assert solution.extra["multistart"] == {"best_start": par["best_start"], "starts": 4}
    report = check_solution(problem, solution, tol=1e-8)
    assert report.valid, report.problems


def _failing_first(fn: Callable[[Any], Any], items: Sequence[Any]) -> list[TaskOutcome]:
    """A map whose first task's worker died."""
    return [Outcome(False, error="worker died"), *serial_map(fn, items[1:])]


def test_a_task_that_did_not_return_is_a_failed_start(doc: dict[str, Any]) -> None:
    full = multistart(doc, starts=3, seed=1, map_fn=serial_map)
    part = multistart(doc, starts=3, seed=1, map_fn=_failing_first)
    assert part["runs"][0] == {"start": 0, "status": "task: worker died", "valid": False,
                               "objective": None, "max_violation": None}
    def same(r: dict[str, Any]) -> dict[str, Any]:
        return {k: v for k, v in r.items() if k != "seconds"}

    assert [same(r) for r in part["runs"][1:]] == [same(r) for r in full["runs"][1:]]
    valid = [r for r in full["runs"][1:] if r["valid"]]
    assert part["objective"] == min(r["objective"] for r in valid)

    def nothing(fn: Callable[[Any], Any], items: Sequence[Any]) -> list[TaskOutcome]:
        return [Outcome(False, error="cancelled") for _ in items]

    none = multistart(doc, starts=2, seed=1, map_fn=nothing)
    assert none["status"] == "no_valid_start" and none["best_start"] is None
    assert solution_from_multistart(doc, none) is None


def test_the_programme_is_built_once_per_process(doc: dict[str, Any]) -> None:
    store: dict[str, Any] = {}
    builds: list[str] = []

    def cache(key: str, build: Callable[[], Any]) -> Any:
        if key not in store:
            builds.append(key)
            store[key] = build()
        return store[key]

    multistart(doc, starts=3, seed=2, map_fn=serial_map, cache=cache)
    assert len(builds) == 2 and any(k.endswith("-problem") for k in builds)
    multistart(doc, starts=2, seed=2, map_fn=serial_map, cache=cache)
    assert len(builds) == 2                       # warm: the same problem text, no rebuild


def test_a_batch_solves_every_problem_as_the_serial_solve(
        problem: LayoutProblem, doc: dict[str, Any]) -> None:
    items = [{**doc, "starts": 2, "seed": 1}, {"problem": {"hexapods": []}, "source": None}]
    out = solve_batch(items, map_fn=serial_map)
    assert out["problems"] == 2
    assert out["results"][0]["objective"] == optimise(problem, starts=2, seed=1).objective
    assert out["results"][1]["error"].startswith("ProblemError:")
