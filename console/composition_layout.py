"""Composition root of ``cell layout``: the only console module that imports :mod:`sim.layout`.

The command module (:mod:`console.commands.layout`) calls these functions and never touches
``sim`` itself (tests/test_architecture.py).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml

from sim.layout.check import CheckReport, check_solution
from sim.layout.errors import LayoutError, ProblemError
from sim.layout.geometry_shapes import ShapeFileError
from sim.layout.modular import modular_problem
from sim.layout.problem import LayoutProblem, load_problem, problem_to_yaml
from sim.layout.solution import LayoutSolution, load_solution

__all__ = ["CheckReport", "LayoutError", "LayoutProblem", "LayoutSolution", "ProblemError",
           "ShapeFileError", "check", "example_headlights_yaml", "example_modular_yaml",
           "load_problem", "load_solution", "plan", "plot_layout", "plot_plan", "solve"]


def solve(problem: LayoutProblem, *, starts: int | None = None, seed: int | None = None,
          progress: Callable[[str], None] | None = None) -> LayoutSolution:
    """Optimise the layout; with ``constraints.collisions`` set, with the collision rows (3.22)
    of :func:`sim.layout.collision_solve.optimise_with_collisions` and exact FCL verification
    (``min_clearance``, margin ``collision``)."""
    from sim.layout.collision_solve import optimise_with_collisions

    solution: LayoutSolution = optimise_with_collisions(problem, starts=starts, seed=seed,
                                                        progress=progress)
    return solution


def check(problem: LayoutProblem, solution: LayoutSolution, tol: float = 1e-7) -> CheckReport:
    """Independent re-derivation of every top plate and margin (plus FCL when configured)."""
    return check_solution(problem, solution, tol)


def example_modular_yaml(n_workpieces: int, n_hexapods: int, *, seed: int, bases: str,
                         base_box: float | None, min_base_distance: float | None) -> str:
    """YAML of a modular-workpiece problem (thesis 4.2)."""
    problem = modular_problem(n_workpieces, n_hexapods, seed=seed, bases=bases,
                              base_box=base_box, min_base_distance=min_base_distance)
    return problem_to_yaml(problem)


def example_headlights_yaml(*, collisions: bool = True) -> str:
    """YAML of the two-headlight problem (thesis 4.2.3)."""
    from sim.layout.examples_headlights import headlights_problem

    return yaml.safe_dump(headlights_problem(collisions=collisions), sort_keys=False,
                          default_flow_style=None, width=100)


def plan(problem: LayoutProblem, solution: LayoutSolution, from_workpiece: str,
         to_workpiece: str) -> Any:
    """Reconfiguration plan A -> B (3.23), see :func:`sim.layout.paths.plan_reconfiguration`."""
    from sim.layout.paths import plan_reconfiguration

    return plan_reconfiguration(problem, solution, from_workpiece, to_workpiece)


def plot_layout(problem: LayoutProblem, solution: LayoutSolution, path: Path) -> None:
    """PNG of the layout (Figs. 4.5-4.9)."""
    from sim.layout.plots import plot_layout as _plot_layout

    _plot_layout(problem, solution, path)


def plot_plan(problem: LayoutProblem, solution: LayoutSolution, plan_: Any, path: Path) -> None:
    """PNG of leg lengths along a reconfiguration path (Fig. 3.4)."""
    from sim.layout.plots import plot_plan as _plot_plan

    _plot_plan(problem, solution, plan_, path)
