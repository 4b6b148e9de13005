"""Layout runs as background jobs: parameters checked once, the run of each kind, its summary.

Three kinds of layout job (the worker's registry names them, see the console's composition):

* ``layout`` -- one problem, :func:`sim.layout.collision_solve.optimise_with_collisions`
  (:func:`optimise_job`); params :func:`layout_params`;
* ``layout_multistart`` -- best of K starts, one pool task per start (:func:`multistart_job`,
  :func:`sim.layout.multistart.multistart`); params :func:`multistart_params`; the result
  carries the best start's layout as ``solution``;
* ``layout_batch`` -- one pool task per problem (:func:`batch_job`); params
  :func:`batch_params`.

The parameter functions read a problem file once, at the boundary (a bad file fails at
submit, not in the worker), and store its content (a queued job does not change when the file
is edited later) with its absolute path as ``source`` (relative mesh paths still resolve).
``starts`` is resolved at submit (default: the problem file's), so the job and a direct run
draw the same K start points. ``cluster`` and ``workers`` of the pool kinds are stored so that
``cell worker`` runs the job on the same pool.

The solvers (CasADi, FCL) are imported when a job runs, not with this module. The job
functions take plain callbacks (progress messages, IPOPT's iteration hook, a task
map); the engine's job runners (:mod:`engine.operations.layout_jobs`) adapt them to a job's
progress records and cancel flag.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from engine.errors import BadInput

from .errors import LayoutError
from .geometry_shapes import ShapeFileError, pieces_from_workpiece
from .problem import check_starts, problem_from_dict, problem_from_doc, with_time_limit
from .reading import read_yaml
from .solution import FEASIBILITY_TOL, LayoutSolution
from .tasks import Cache, TaskMap, no_cache

__all__ = ["batch_job", "batch_params", "layout_params", "multistart_job", "multistart_params",
           "optimise_job", "solution_json", "summarise_batch", "summarise_layout",
           "summarise_multistart", "task_line"]


def layout_params(path: str | Path, *, starts: int | None = None,
                  seed: int | None = None) -> tuple[dict[str, Any], str]:
    """Parameters ``{problem, source, starts, seed}`` of a ``layout`` job, and its label.

    The file is read once, through the same safe reader as ``cell layout solve``
    (:func:`sim.layout.reading.read_yaml`: size cap, UTF-8, no alias bombs, no duplicate keys),
    and the stored mapping is the parsed one; its meshes are loaded now, so that a problem the
    worker would fail on is refused at submit.

    Raises
    ------
    BadInput
        When the file cannot be read or is not a valid layout problem (meshes included), or
        ``starts`` is outside [1, max_starts].
    """
    source = Path(path).expanduser().absolute()
    try:
        data = read_yaml(source, "problem file")
        problem = problem_from_dict(data, source=source)
        if problem.collisions is not None:
            for w in problem.workpieces:
                pieces_from_workpiece(w)
    except (LayoutError, ShapeFileError, ValueError) as exc:
        raise BadInput(f"{source}: not a usable layout problem: {exc}") from None
    try:
        check_starts(starts)
    except LayoutError as exc:
        raise BadInput(str(exc)) from None
    params = {"problem": data, "source": str(source),
              "starts": int(problem.starts if starts is None else starts), "seed": seed}
    return params, source.name


def _check_pool_options(seed: int | None, workers: int | None) -> None:
    if seed is not None and seed < 0:
        raise BadInput(f"Expected --seed >= 0, got {seed}")
    if workers is not None and workers < 1:
        raise BadInput(f"Expected --workers >= 1, got {workers}")


def multistart_params(path: str | Path, *, starts: int | None = None, seed: int | None = None,
                      cluster: str | None = None, workers: int | None = None,
                      time_limit: float | None = None) -> tuple[dict[str, Any], str]:
    """Parameters of a ``layout_multistart`` job (also what ``cell layout multistart`` runs)
    and its label: :func:`layout_params` plus ``cluster`` and ``workers``; ``time_limit``
    (``--time-limit``, s) replaces the problem's ``solver.time_limit``, which bounds the whole
    multi-start (:mod:`sim.layout.multistart`).

    Raises
    ------
    BadInput
        The file is unreadable or not a valid problem, ``starts < 1``, ``seed < 0``,
        ``workers < 1``, ``time_limit`` not in (0, max_time_limit], or the problem has
        collision constraints (3.22): their serial rounds do not split into independent
        starts -- use ``cell layout batch`` or ``cell layout solve``.
    """
    _check_pool_options(seed, workers)
    params, label = layout_params(path, starts=starts, seed=seed)
    problem = problem_from_doc(params)
    if time_limit is not None:
        try:
            params["problem"] = with_time_limit(problem, time_limit).raw
        except LayoutError as exc:
            raise BadInput(str(exc)) from None
    if problem.collisions is not None:
        raise BadInput(f"{params['source']}: has collision constraints (3.22), which the "
                       "parallel multi-start does not handle; use `cell layout batch PROBLEM` or "
                       "`cell layout solve PROBLEM` for this problem")
    params.update(cluster=cluster or None, workers=workers)
    return params, label


def batch_params(paths: Sequence[str | Path], *, starts: int | None = None,
                 seed: int | None = None, cluster: str | None = None,
                 workers: int | None = None) -> tuple[dict[str, Any], str]:
    """Parameters ``{problems: [layout params...], cluster, workers}`` of a ``layout_batch``
    job (every problem checked now) and its label.

    Raises
    ------
    BadInput
        No problem, or a file unreadable / not a valid problem (the message names it), or
        ``starts < 1``, ``seed < 0``, ``workers < 1``.
    """
    if not paths:
        raise BadInput("Expected at least one PROBLEM.yaml, got none")
    _check_pool_options(seed, workers)
    problems, labels = [], []
    for path in paths:
        params, label = layout_params(path, starts=starts, seed=seed)
        problems.append(params)
        labels.append(label)
    label = f"{len(labels)} problems: " + ", ".join(labels)
    return ({"problems": problems, "cluster": cluster or None, "workers": workers},
            label if len(label) <= 80 else label[:79] + "\u2026")


#: ``on_stage(phase, round, rounds, start, starts)`` before each solve of a ``layout`` job:
#: ``phase`` ``"start"``, ``"elastic"`` or ``"restart"`` (:data:`sim.layout.optimise.
#: StartHook`), the collision round (0 first) of ``rounds`` (1 without collision constraints;
#: None with them: a few, known only at the end), the start k of K (or re-solve i of n).
StageHook = Callable[[str, int, int | None, int, int], None]


def optimise_job(params: dict[str, Any], *, progress: Callable[[str], None],
                 on_iteration: Callable[[int, float, float], bool],
                 on_stage: StageHook | None = None) -> dict[str, Any]:
    """Run of a ``layout`` job: :func:`optimise_with_collisions` of the stored problem.

    Parameters
    ----------
    params : dict
        :func:`layout_params`.
    progress : callable
        One-line messages (the problem's size first, then the solver's).
    on_iteration : callable
        ``on_iteration(iteration, objective, violation) -> stop`` after every IPOPT iteration,
        over all starts and collision rounds (iteration 0 begins a solve); returning True
        stops IPOPT (``User_Requested_Stop``).
    on_stage : StageHook, optional
        Before each solve: which round, start or re-solve the iterations that follow belong to.

    Returns
    -------
    dict
        :meth:`LayoutSolution.to_dict` (an infeasible layout is a result too).
    """
    from .collision_solve import optimise_with_collisions

    problem = problem_from_doc(params)
    starts = int(params.get("starts") or problem.starts)
    progress(f"layout: {problem.n_workpieces} workpieces x {problem.n_hexapods} hexapods, "
             f"{starts} start(s)")
    rounds = 1 if problem.collisions is None else None
    round_ = [-1]

    def on_start(phase: str, k: int, n: int) -> None:
        if phase == "start" and k == 0:   # every collision round begins with its start 0
            round_[0] += 1
        if on_stage is not None:
            on_stage(phase, max(round_[0], 0), rounds, k, n)

    solution = optimise_with_collisions(problem, starts=starts, seed=params.get("seed"),
                                        progress=progress, on_iteration=on_iteration,
                                        on_start=on_start)
    out: dict[str, Any] = solution.to_dict()
    return out


def multistart_job(params: dict[str, Any], map_fn: TaskMap, progress: Callable[[str], None],
                   *, cache: Cache = no_cache) -> dict[str, Any]:
    """Run of a ``layout_multistart`` job: :func:`~sim.layout.multistart.multistart` plus the
    best start's layout as ``solution`` (what the Jobs screen shows, plots and accepts)."""
    from .multistart import multistart, solution_from_multistart

    doc = {"problem": params["problem"], "source": params.get("source")}
    starts = int(params.get("starts") or problem_from_doc(doc).starts)
    progress(f"layout multi-start: {starts} starts")
    out = multistart(doc, starts=starts, seed=params.get("seed"), map_fn=map_fn, cache=cache)
    solution = solution_from_multistart(doc, out)
    out["solution"] = None if solution is None else solution.to_dict()
    return out


def batch_job(params: dict[str, Any], map_fn: TaskMap, progress: Callable[[str], None]
              ) -> dict[str, Any]:
    """Run of a ``layout_batch`` job: :func:`~sim.layout.multistart.solve_batch`."""
    from .multistart import solve_batch

    problems = list(params["problems"])
    progress(f"layout batch: {len(problems)} problems")
    return solve_batch(problems, map_fn=map_fn)


def solution_json(d: dict[str, Any]) -> str:
    """Indented JSON text of a solution mapping (a batch result), non-finite floats as null.

    Raises
    ------
    BadInput
        When ``d`` is not a solution mapping (e.g. the error entry of a failed task).
    """
    try:
        return LayoutSolution.from_dict(d).to_json()
    except LayoutError as exc:
        raise BadInput(f"not a layout solution: {exc}") from None


def task_line(value: dict[str, Any]) -> tuple[float | None, str]:
    """``(objective, status)`` of a finished start or batch problem, for its progress line."""
    return value.get("objective"), str(value.get("status", ""))


def summarise_layout(result: dict[str, Any]) -> dict[str, Any]:
    """Status, validity, objective, iterations and largest violation of a layout result."""
    return {"status": result["status"],
            "valid": bool(result["status"] == "optimal"
                          and result["max_violation"] <= FEASIBILITY_TOL),
            "objective": result["objective"], "iterations": result["iterations"],
            "max_violation": result["max_violation"]}


def summarise_multistart(result: dict[str, Any]) -> dict[str, Any]:
    """Status, number of starts, best start and its objective of a multi-start result."""
    return {k: result.get(k) for k in ("status", "starts", "best_start", "objective")}


def summarise_batch(result: dict[str, Any]) -> dict[str, Any]:
    """Number of problems of a batch result."""
    return {"problems": result.get("problems")}
