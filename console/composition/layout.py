"""Wiring of ``cell layout`` (solve, check, plan, examples, multistart, batch, submit).

The command modules (:mod:`console.commands.layout`, :mod:`console.commands.layout_multi`,
:mod:`console.commands.jobs`) and the Jobs screen take these names and never import
:mod:`sim`. Everything here is :mod:`sim.layout` as it is, or bound to a task pool of
:mod:`engine.parallel` (its map, with the worker-process cache :func:`engine.parallel.warm`).
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

from engine.jobs import Job, JobQueue
from engine.operations.layout_jobs import LAYOUT
from engine.parallel import OnResult, TaskPool, warm
from sim.layout.check import CheckReport, check_solution
from sim.layout.errors import LayoutError, ProblemError
from sim.layout.examples_headlights import headlights_yaml
from sim.layout.geometry_shapes import ShapeFileError
from sim.layout.jobs import (
    batch_job,
    batch_params,
    layout_params,
    multistart_job,
    multistart_params,
    solution_json,
)
from sim.layout.modular import modular_problem
from sim.layout.multistart import NOT_STARTED
from sim.layout.problem import (
    LayoutProblem,
    check_starts,
    load_problem,
    problem_to_yaml,
    with_time_limit,
)
from sim.layout.reading import MAX_LENGTH, layout_limits
from sim.layout.solution import LayoutSolution, load_solution

__all__ = ["MAX_LENGTH", "NOT_STARTED", "CheckReport", "LayoutError", "LayoutProblem",
           "LayoutSolution", "ProblemError", "ShapeFileError", "batch_params", "check",
           "check_starts",
           "example_headlights_yaml", "example_modular_yaml", "layout_limits", "load_problem",
           "load_solution", "multistart", "multistart_params", "plan", "plot_layout", "plot_plan",
           "solution_json", "solve", "solve_batch", "submit_layout", "with_time_limit"]

#: ``cell layout check``: independent re-derivation (plus FCL when configured).
check = check_solution
#: ``cell layout example headlights``.
example_headlights_yaml = headlights_yaml


#: Receives one-line progress messages.
ProgressSink = Callable[[str], None]


def _quiet(message: str) -> None:
    """Progress sink of the direct runs: their progress is one line per finished task."""


def solve(problem: LayoutProblem, *, starts: int | None = None, seed: int | None = None,
          progress: ProgressSink | None = None) -> LayoutSolution:
    """``cell layout solve``: :func:`sim.layout.collision_solve.optimise_with_collisions`
    (the collision rounds (3.22) and the exact FCL check when configured)."""
    from sim.layout.collision_solve import optimise_with_collisions

    solution: LayoutSolution = optimise_with_collisions(problem, starts=starts, seed=seed,
                                                        progress=progress)
    return solution


def example_modular_yaml(n_workpieces: int, n_hexapods: int, *, seed: int, bases: str,
                         base_box: float | None, min_base_distance: float | None) -> str:
    """YAML of a modular-workpiece problem (thesis 4.2)."""
    return problem_to_yaml(modular_problem(n_workpieces, n_hexapods, seed=seed, bases=bases,
                                           base_box=base_box,
                                           min_base_distance=min_base_distance))


def plan(problem: LayoutProblem, solution: LayoutSolution, from_workpiece: str,
         to_workpiece: str) -> Any:
    """Reconfiguration plan A -> B (3.23), :func:`sim.layout.paths.plan_reconfiguration`."""
    from sim.layout.paths import plan_reconfiguration

    return plan_reconfiguration(problem, solution, from_workpiece, to_workpiece)


def plot_layout(problem: LayoutProblem, solution: LayoutSolution, path: Path) -> None:
    """PNG of the layout (Figs. 4.5-4.9), :func:`sim.layout.plots.plot_layout`."""
    from sim.layout.plots import plot_layout as draw

    draw(problem, solution, path)


def plot_plan(problem: LayoutProblem, solution: LayoutSolution, plan_: Any, path: Path) -> None:
    """PNG of leg lengths along a reconfiguration path (Fig. 3.4)."""
    from sim.layout.plots import plot_plan as draw

    draw(problem, solution, plan_, path)


def multistart(params: dict[str, Any], pool: TaskPool,
               on_result: OnResult | None = None) -> dict[str, Any]:
    """:func:`sim.layout.jobs.multistart_job` of :func:`multistart_params` on ``pool``."""
    return multistart_job(params, partial(pool.map, on_result=on_result), _quiet, cache=warm)


def solve_batch(params: dict[str, Any], pool: TaskPool,
                on_result: OnResult | None = None) -> dict[str, Any]:
    """:func:`sim.layout.jobs.batch_job` of :func:`batch_params` on ``pool``."""
    return batch_job(params, partial(pool.map, on_result=on_result), _quiet)


def submit_layout(queue: JobQueue, path: str | Path, *, starts: int | None = None,
                  seed: int | None = None) -> Job:
    """Check the problem file and queue a ``"layout"`` job (``cell layout submit``, the Jobs
    screen)."""
    params, label = layout_params(path, starts=starts, seed=seed)
    return queue.submit(LAYOUT, params, label=label)

