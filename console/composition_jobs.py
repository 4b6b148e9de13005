"""Composition root of background jobs: the job-kind registry the worker runs.

The engine's worker knows no job kinds; this module (the only jobs module that imports
:mod:`sim`) registers them:

* ``"layout"`` -- fixture layout optimisation (:func:`sim.layout.collision_solve.
  optimise_with_collisions`, thesis 3.1/3.22) of a problem submitted with
  ``cell layout submit``. Progress: one record per IPOPT iteration (objective, largest scaled
  constraint violation in m or rad, iteration counted over all starts and rounds), throttled
  by the job context, plus the solver's one-line messages; ``fraction`` is the share of starts
  done. A cancel stops IPOPT at its next iteration (``User_Requested_Stop``) and the job at
  the next message. The result is :meth:`LayoutSolution.to_dict` (an infeasible layout is a
  succeeded job whose summary says ``valid: false``).
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import yaml

from engine.errors import BadInput, EngineError
from engine.jobs import Job, JobContext, JobKind, JobQueue
from sim.layout.errors import LayoutError
from sim.layout.geometry_shapes import ShapeFileError
from sim.layout.problem import LayoutProblem, load_problem, problem_from_dict
from sim.layout.solution import LayoutSolution

__all__ = ["LAYOUT", "LAYOUT_KIND", "layout_job_problem", "layout_job_solution", "layout_params",
           "registry", "run_layout", "submit_layout", "summarise_layout"]

#: Kind name of layout jobs.
LAYOUT_KIND = "layout"

log = logging.getLogger("console.jobs")


def layout_params(path: str | Path, *, starts: int | None = None,
                  seed: int | None = None) -> tuple[dict[str, Any], str]:
    """Parameters of a layout job and its label, checked now (fail at submit, not in the worker).

    The problem file's content is stored in the job (later edits of the file do not change a
    queued job); ``source`` keeps its absolute path so relative mesh paths still resolve.

    Raises
    ------
    BadInput
        When the file cannot be read or is not a valid layout problem.
    """
    source = Path(path).expanduser().absolute()
    try:
        load_problem(source)
        data = yaml.safe_load(source.read_text(encoding="utf-8"))
    except (LayoutError, ShapeFileError, ValueError, OSError, yaml.YAMLError) as exc:
        raise BadInput(f"{source}: not a usable layout problem: {exc}") from None
    if starts is not None and starts < 1:
        raise BadInput(f"Expected --starts >= 1, got {starts}")
    params = {"problem": data, "source": str(source), "starts": starts, "seed": seed}
    return params, source.name


def submit_layout(queue: JobQueue, path: str | Path, *, starts: int | None = None,
                  seed: int | None = None) -> Job:
    """Check the problem file and queue a ``"layout"`` job (CLI and the Jobs screen)."""
    params, label = layout_params(path, starts=starts, seed=seed)
    return queue.submit(LAYOUT_KIND, params, label=label)


def _problem(params: dict[str, Any]) -> LayoutProblem:
    return problem_from_dict(params["problem"], source=Path(params["source"]))


def layout_job_problem(queue: JobQueue, job_id: str) -> LayoutProblem:
    """The problem a layout job was submitted with (for the results table and plot)."""
    return _problem(queue.params(job_id))


def layout_job_solution(queue: JobQueue, job_id: str) -> LayoutSolution:
    """The solution of a succeeded layout job (raises NotFound when it has none)."""
    return LayoutSolution.from_dict(queue.result(job_id))


def run_layout(ctx: JobContext) -> dict[str, Any]:
    """Runner of ``"layout"`` jobs (see the module docstring)."""
    from sim.layout.collision_solve import optimise_with_collisions

    params = ctx.params
    problem = _problem(params)
    n_starts = int(params.get("starts") or problem.starts)
    state = {"total": 0, "solves": 0}

    def on_iteration(iteration: int, objective: float, violation: float) -> bool:
        if iteration == 0:
            state["solves"] += 1
        state["total"] += 1
        try:
            ctx.report(iteration=state["total"], objective=objective, violation=violation,
                       fraction=min((state["solves"] - 1) / n_starts, 0.99), check=False)
        except EngineError as exc:  # store busy: skip this record, never raise into IPOPT
            log.warning("progress not written: %s", exc)
        return ctx.should_stop()

    def say(message: str) -> None:
        ctx.report(message=message)

    ctx.report(message=f"layout: {problem.n_workpieces} workpieces x {problem.n_hexapods} "
                       f"hexapods, {n_starts} start(s)", fraction=0.0)
    solution = optimise_with_collisions(problem, starts=n_starts, seed=params.get("seed"),
                                        progress=say, on_iteration=on_iteration)
    ctx.check()
    ctx.report(message=f"done: {solution.status}, objective {solution.objective:.6g}",
               fraction=1.0)
    result: dict[str, Any] = solution.to_dict()
    return result


def summarise_layout(result: dict[str, Any]) -> dict[str, Any]:
    """Status, validity, objective, iterations and largest violation of a layout result."""
    return {"status": result["status"], "valid": bool(result["status"] == "optimal"
                                                      and result["max_violation"] <= 1e-8),
            "objective": result["objective"], "iterations": result["iterations"],
            "max_violation": result["max_violation"]}


#: The ``"layout"`` job kind.
LAYOUT = JobKind(LAYOUT_KIND, run_layout, summarise_layout,
                 "fixture layout optimisation (thesis 3.1)")


def registry() -> dict[str, JobKind]:
    """Every job kind the console's worker runs."""
    from .composition_layout_pool import LAYOUT_BATCH, LAYOUT_MULTISTART
    from .composition_search import LAYOUT_SEARCH

    return {k.name: k for k in (LAYOUT, LAYOUT_MULTISTART, LAYOUT_BATCH, LAYOUT_SEARCH)}
