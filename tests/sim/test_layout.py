"""Layout optimisation (3.9)-(3.21): derivatives, recovery of a constructed layout,
infeasibility, problem-file validation and JSON round trips."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import yaml

from sim.hexapod import check_pose, default_geometry
from sim.layout.check import check_solution
from sim.layout.errors import ProblemError
from sim.layout.modular import modular_problem
from sim.layout.nlp import LayoutNLP, pack
from sim.layout.optimise import optimise
from sim.layout.problem import (
    Anchor,
    HexapodSpec,
    LayoutProblem,
    WorkpieceSpec,
    load_problem,
    problem_from_dict,
    problem_to_dict,
)
from sim.layout.solution import LayoutSolution, load_solution
from sim.layout.start import thesis_guess
from sim.layout.symbolic import build_pair_function, rotation_angle_squared
from sim.layout.verify import criterion, rot_z4, top2base_from_layout
from skills.rotations import pose_from_transform, transform_from_pose

GEOM = default_geometry()


def _random_top2base(rng: np.random.Generator) -> np.ndarray:
    while True:
        p = np.concatenate([rng.uniform(-0.03, 0.03, 3), rng.uniform(-0.15, 0.15, 3)])
        p[2] += GEOM.neutral_height
        T = transform_from_pose(p)
        if not check_pose(GEOM, T):
            return T


def constructed_problem(seed: int, n_workpieces: int = 2, n_hexapods: int = 3
                        ) -> tuple[LayoutProblem, np.ndarray]:
    """Bases, workpieces and reachable top plates first; anchors A_ij derived from (3.9)."""
    rng = np.random.default_rng(seed)
    C = transform_from_pose(GEOM.centering)
    bases = np.array([[0.32 * np.cos(a), 0.32 * np.sin(a), 0, 0, 0, rng.uniform(-np.pi, np.pi)]
                      for a in 2 * np.pi * np.arange(n_hexapods) / n_hexapods])
    hexapods = []
    for i in range(n_hexapods):
        bounds = np.stack([np.full(6, -np.inf), np.full(6, np.inf)])
        bounds[:, 2:5] = 0.0  # planar (4.4)
        hexapods.append(HexapodSpec(f"H{i + 1}", GEOM, bounds))
    workpieces = []
    for j in range(n_workpieces):
        pw = np.array([0, 0, 0.3, 0, 0, 0]) + np.concatenate(
            [rng.uniform(-0.03, 0.03, 3), rng.uniform(-0.1, 0.1, 3)])
        W = transform_from_pose(pw)
        anchors = []
        for i in range(n_hexapods):
            theta = rng.uniform(-np.pi, np.pi)
            A = np.linalg.solve(W, transform_from_pose(bases[i]) @ _random_top2base(rng) @ C
                                @ np.linalg.inv(rot_z4(theta)))
            anchors.append(Anchor(pose_from_transform(A), True))
        desired = pw + np.concatenate([rng.normal(0, 0.01, 3), rng.normal(0, 0.03, 3)])
        workpieces.append(WorkpieceSpec(f"W{j + 1}", desired, tuple(anchors),
                                        np.stack([np.full(6, -np.inf), np.full(6, np.inf)])))
    return LayoutProblem(tuple(hexapods), tuple(workpieces), min_base_distance=0.28), bases


def test_pair_function_matches_numpy_and_finite_differences() -> None:
    rng = np.random.default_rng(0)
    pf = build_pair_function(GEOM, 0.1)
    x = ca.SX.sym("x", 13)
    anchor = np.array([0.3, 0.05, -0.02, 0.1, -0.05, 0.4])
    cost, rows, T = pf.function(x[:6], x[6:12], x[12], anchor)
    f = ca.Function("f", [x], [ca.vertcat(cost, rows)])
    jac = ca.Function("J", [x], [ca.jacobian(ca.vertcat(cost, rows), x)])
    T_fn = ca.Function("T", [x], [T])
    for _ in range(5):
        x0 = np.concatenate([rng.normal(0, 0.1, 6), rng.normal(0, 0.1, 6) + [0, 0, 0.3, 0, 0, 0],
                             rng.uniform(-np.pi, np.pi, 1)])
        T_np = top2base_from_layout(x0[:6], x0[6:12], anchor, float(x0[12]), GEOM.centering)
        np.testing.assert_allclose(np.array(T_fn(x0)), T_np, atol=1e-12)
        J = np.array(jac(x0))
        h = 1e-6
        J_fd = np.column_stack([(np.array(f(x0 + h * e)) - np.array(f(x0 - h * e))).ravel()
                                / (2 * h) for e in np.eye(13)])
        np.testing.assert_allclose(J, J_fd, rtol=1e-6, atol=1e-7)


@pytest.mark.parametrize("theta", [0.0, 1e-7, 1e-3, 0.01, 0.3, 1.5, 3.0])
def test_exact_rotation_term_and_its_gradient(theta: float) -> None:
    a = ca.SX.sym("a", 3)
    R = ca.SX.eye(3)
    # Rodrigues about a fixed axis, parametrised by a scalar multiple in a[0]
    axis = np.array([1.0, 2.0, 2.0]) / 3.0
    K = ca.DM([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    R = ca.SX.eye(3) + ca.sin(a[0]) * K + (1 - ca.cos(a[0])) * (K @ K)
    f = ca.Function("f", [a], [rotation_angle_squared(R), ca.gradient(rotation_angle_squared(R),
                                                                       a)])
    val, grad = f([theta, 0, 0])
    assert float(val) == pytest.approx(theta**2, rel=1e-9, abs=1e-20)
    assert float(grad[0]) == pytest.approx(2 * theta, rel=1e-6, abs=1e-12)
    assert np.all(np.isfinite(np.array(grad)))


def test_constructed_problem_is_recovered() -> None:
    problem, _ = constructed_problem(seed=5)
    sol = optimise(problem, starts=2, seed=1)
    assert sol.status == "optimal" and sol.valid
    report = check_solution(problem, sol, tol=1e-8)
    assert report.valid, report.problems
    assert min(report.margins.values()) >= -1e-8
    assert sol.objective == pytest.approx(report.objective, rel=1e-9)
    np.testing.assert_array_equal(sol.bases[:, 2:5], 0.0)  # locked DoFs stay locked
    assert len(sol.starts) == 2


def test_multistart_is_no_worse_than_single_start() -> None:
    problem = modular_problem(3, 4, seed=2, bases="planar")
    nlp = LayoutNLP(problem)
    one = optimise(problem, starts=1, nlp=nlp)
    best = optimise(problem, starts=3, seed=7, nlp=nlp)
    assert one.valid and best.valid
    assert best.objective <= one.objective + 1e-9


def test_infeasible_problem_names_binding_constraints() -> None:
    problem = modular_problem(2, 3, seed=1, bases="planar")
    w = problem.workpieces[1]
    scale = np.array([3.0, 3.0, 1, 1, 1, 1])  # a workpiece three times as large (thesis 5)
    big = dataclasses.replace(w, anchors=tuple(Anchor(a.pose * scale, a.conical)
                                               for a in w.anchors))
    problem = dataclasses.replace(problem, workpieces=(problem.workpieces[0], big))
    sol = optimise(problem)
    assert sol.status == "infeasible" and not sol.valid
    assert sol.binding and sol.max_violation > 1e-3
    first = sol.binding[0]
    assert first["hexapod"] in {h.name for h in problem.hexapods}
    assert first["workpiece"] in {w.name for w in problem.workpieces}
    assert first["limit"] in {"leg_max", "leg_min", "base_angle_max", "top_angle_max",
                              "top_rotation", "base_distance"}
    assert first["excess"] > 0


def test_equal_bounds_lock_and_area_bounds_hold() -> None:
    problem = modular_problem(3, 4, seed=0, bases="planar", base_box=0.3)
    sol = optimise(problem)
    assert sol.valid
    assert np.all(np.abs(sol.bases[:, :2]) <= 0.3 + 1e-9)
    np.testing.assert_array_equal(sol.bases[:, 2:5], 0.0)


def test_thesis_guess_implies_neutral_top_plates_for_one_workpiece() -> None:
    problem = modular_problem(1, 3, seed=4, bases="free", min_base_distance=None)
    bases, pws, theta = thesis_guess(problem)
    for i, h in enumerate(problem.hexapods):
        T = top2base_from_layout(bases[i], pws[0], problem.workpieces[0].anchors[i].pose,
                                 theta[0, i], h.geometry.centering)
        np.testing.assert_allclose(T[:3, 3], [0, 0, h.geometry.neutral_height], atol=1e-12)
    assert criterion(problem, bases, pws, theta) == pytest.approx(0.0, abs=1e-20)
    assert pack(bases, pws, theta).shape == (6 * 3 + 6 + 3,)


def _minimal() -> dict:
    return {"hexapods": [{"name": "H1", "base_bounds": {"z": [0, 0]}}],
            "workpieces": [{"name": "W", "desired_pose": [0, 0, 0.3, 0, 0, 0],
                            "anchors": [{"pose": [0, 0, 0, 0, 0, 0]}]}]}


@pytest.mark.parametrize(("edit", "message"), [
    (lambda d: d.pop("hexapods"), "hexapods: expected a non-empty list"),
    (lambda d: d["workpieces"][0].update(desired_pose=[0, 0, 1]),
     "workpieces[0].desired_pose: expected 6 numbers"),
    (lambda d: d["workpieces"][0]["anchors"].append({"pose": [0] * 6}),
     "workpieces[0].anchors: expected one anchor per hexapod (1), got 2"),
    (lambda d: d["hexapods"][0].update(base_bounds={"x": [1, -1]}),
     "hexapods[0].base_bounds.x: expected low <= high"),
    (lambda d: d["hexapods"][0].update(base_bounds={"q": [0, 1]}),
     "hexapods[0].base_bounds.q: unknown key"),
    (lambda d: d.update(weights={"orientation": "high"}),
     "weights.orientation: expected a number"),
    (lambda d: d.update(hexapod={"leg_length": [0.3, 0.2]}), "hexapod: Expected leg_length"),
    (lambda d: d["hexapods"][0].update(neutral_height=-1), "hexapods[0]: Expected neutral_height"),
    (lambda d: d["workpieces"][0]["anchors"][0].update(conical="yes"),
     "workpieces[0].anchors[0].conical: expected true or false"),
    (lambda d: d.update(solver={"starts": 0}), "solver.starts: expected an integer >= 1"),
    (lambda d: d.update(colour="red"), "problem.colour: unknown key"),
])
def test_malformed_problem_names_the_key(edit, message: str) -> None:  # type: ignore[no-untyped-def]
    d = _minimal()
    edit(d)
    with pytest.raises(ProblemError) as info:
        problem_from_dict(d)
    assert str(info.value).startswith(message), str(info.value)
    assert "\n" not in str(info.value)


def test_problem_and_solution_round_trip(tmp_path: Path) -> None:
    problem = modular_problem(2, 3, seed=3, bases="planar", base_box=0.4)
    path = tmp_path / "p.yaml"
    path.write_text(yaml.safe_dump(problem_to_dict(problem)))
    again = load_problem(path)
    assert problem_to_dict(again) == problem_to_dict(problem)
    sol = optimise(again)
    (tmp_path / "s.json").write_text(sol.to_json())
    back = load_solution(tmp_path / "s.json")
    assert json.loads(back.to_json()) == json.loads(sol.to_json())
    assert isinstance(LayoutSolution.from_dict(sol.to_dict()), LayoutSolution)
    with pytest.raises(ProblemError, match="not valid YAML"):
        (tmp_path / "bad.yaml").write_text("hexapods: [\n")
        load_problem(tmp_path / "bad.yaml")


def test_iteration_limit_is_reported_as_such() -> None:
    problem = dataclasses.replace(modular_problem(3, 4, seed=2, bases="planar"),
                                  max_iterations=2)
    sol = optimise(problem)
    assert sol.status == "iteration_limit" and not sol.valid
    assert sol.solver_status == "Maximum_Iterations_Exceeded"


class _KeepBaseRight:
    """A toy extra-constraint family: base of H1 at x >= 0.35 (exercises the 3.22 hook)."""

    name = "toy"

    def build(self, problem: LayoutProblem, variables):  # type: ignore[no-untyped-def]
        from sim.layout.nlp import ConstraintBlock

        return ConstraintBlock(variables.bases[0][0], np.array([0.35]), np.array([np.inf]),
                               [{"hexapod": "H1", "workpiece": None, "leg": None,
                                 "limit": "toy"}], np.ones(1))

    def verify(self, problem: LayoutProblem, bases: np.ndarray, workpieces: np.ndarray,
               theta: np.ndarray) -> dict[str, float]:
        return {"toy": float(bases[0, 0] - 0.35)}


def test_extra_constraint_hook() -> None:
    problem = modular_problem(2, 3, seed=1, bases="planar")
    sol = optimise(problem, extra_constraints=[_KeepBaseRight()])
    assert sol.valid and sol.bases[0, 0] >= 0.35 - 1e-8
    assert sol.margins["toy"] >= -1e-8


def test_per_hexapod_geometry_override_round_trips() -> None:
    d = problem_to_dict(modular_problem(2, 3, seed=1, bases="planar"))
    d["hexapods"][1]["leg_length"] = [0.21, 0.33]
    problem = problem_from_dict(d)
    assert problem.hexapods[1].geometry.leg_length == (0.21, 0.33)
    assert problem.hexapods[0].geometry.leg_length == (0.20, 0.32)
    again = problem_from_dict(problem_to_dict(problem))
    assert [h.geometry.to_dict() for h in again.hexapods] == \
        [h.geometry.to_dict() for h in problem.hexapods]
    assert optimise(problem).valid
