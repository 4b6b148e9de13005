"""Multi-start (best of K, thesis 3.1/4.2) and batches of layout problems over a task map.

* :func:`multistart` solves the K starts of :func:`sim.layout.optimise.optimise` as K
  independent tasks: the start points are :func:`sim.layout.start.start_points` (the same
  function the serial solve calls), each task runs IPOPT from its point on the problem's
  programme (:func:`solve_start`; built once per worker process through the task's
  :data:`~sim.layout.tasks.Cache`) and re-checks its end point with
  :func:`~sim.layout.optimise.objective_and_margins`. The best valid start (least objective,
  the first on ties) is therefore the one the serial multi-start with the same seed picks.
  Problems with collision constraints (3.22) need the serial rounds of
  :func:`~sim.layout.collision_solve.optimise_with_collisions`: solve those in a batch.
* :func:`solution_from_multistart` turns the best start into a :class:`LayoutSolution`.
* :func:`solve_batch`: one task per problem, each a whole
  :func:`~sim.layout.collision_solve.optimise_with_collisions` with its own starts and seed.

The tasks run wherever the :class:`~sim.layout.tasks.TaskMap` sends them; a task that did not
return (an exception, a dead worker, a cancelled map) is a failed entry, never a crash.

``solver.time_limit`` bounds the whole multi-start, not only each start: every task carries
one deadline (wall clock, ``time.time()``, the same in every process of the machine), IPOPT
stops at it mid-solve, and a start that begins after it is not solved (status
:data:`NOT_STARTED`). The result is then ``time_limit``, with the best valid start among those
that ran (the same rule as :func:`sim.layout.optimise.optimise`). Starting the worker processes
and building the programme in each come on top.
A problem travels to the tasks as its document ``{"problem": mapping, "source": path or None}``
(``source`` resolves relative mesh paths), so every worker parses the same text.
"""

from __future__ import annotations

import hashlib
import json
import time
from functools import partial
from typing import Any

import numpy as np

from skills.rotations import pose_from_transform

from .nlp import LayoutNLP, unpack
from .optimise import CONVERGED, objective_and_margins
from .problem import LayoutProblem, problem_from_doc
from .solution import FEASIBILITY_TOL, LayoutSolution
from .start import start_points
from .tasks import Cache, TaskMap, no_cache
from .verify import criterion, layout_margins, max_violation, top_plates

__all__ = ["NOT_STARTED", "multistart", "solution_from_multistart", "solve_batch",
           "solve_problem", "solve_start"]

#: Status of a start that began after the multi-start's time limit (nothing was solved).
NOT_STARTED = "not_started: time limit"

def _programme_key(doc: dict[str, Any]) -> str:
    text = json.dumps(doc["problem"], sort_keys=True, default=str)
    return "layout-nlp-" + hashlib.sha1(text.encode()).hexdigest()


def solve_start(item: dict[str, Any], cache: Cache = no_cache) -> dict[str, Any]:
    """Task: IPOPT from one start point of a multi-start.

    Parameters
    ----------
    item : dict
        The problem document plus ``x0`` (list, the start point) and ``start`` (its index).
    cache : Cache
        Keeps the parsed problem and its programme warm across the tasks of one process.

    Returns
    -------
    dict
        ``start``, ``status`` (IPOPT's, or :data:`NOT_STARTED`), ``iterations``,
        ``objective`` (3.15), ``max_violation`` (m or rad), ``seconds`` (IPOPT's), ``valid``
        (converged and within :data:`FEASIBILITY_TOL`), ``timed_out`` (stopped by the
        multi-start's deadline, ``item["deadline"]``, or never started) and ``x`` (the end
        point, list; None when not started).
    """
    deadline: float | None = item.get("deadline")
    if deadline is not None and time.time() >= deadline:
        return _not_started(item["start"])
    key = _programme_key(item)
    problem: LayoutProblem = cache(key + "-problem", lambda: problem_from_doc(item))
    nlp: LayoutNLP = cache(key, lambda: LayoutNLP(problem))
    if deadline is not None and time.time() >= deadline:     # the build took the time left
        return _not_started(item["start"])
    stop_at = None if deadline is None else time.monotonic() + (deadline - time.time())
    res = nlp.solve(np.asarray(item["x0"], dtype=float), deadline=stop_at)
    obj, margins = objective_and_margins(problem, res["x"], nlp.extra_constraints)
    viol = max_violation(margins)
    return {"start": item["start"], "status": res["return_status"],
            "iterations": int(res["iterations"]), "objective": float(obj),
            "max_violation": float(viol), "seconds": float(res["seconds"]),
            "valid": bool(res["return_status"] in CONVERGED and viol <= FEASIBILITY_TOL),
            "timed_out": bool(res["timed_out"]),
            "x": np.asarray(res["x"], dtype=float).tolist()}


def _not_started(start: int) -> dict[str, Any]:
    return {"start": start, "status": NOT_STARTED, "iterations": 0, "objective": None,
            "max_violation": None, "seconds": 0.0, "valid": False, "timed_out": True,
            "x": None}


def multistart(doc: dict[str, Any], *, starts: int, seed: int | None, map_fn: TaskMap,
               cache: Cache = no_cache) -> dict[str, Any]:
    """Best of ``starts`` starts, one :func:`solve_start` task per start.

    Parameters
    ----------
    doc : dict
        ``{"problem": mapping, "source": path or None}``; no collision constraints.
    starts : int
        K >= 1.
    seed : int or None
        Seed of the start points (default: the problem's).
    map_fn : TaskMap
        Runs the tasks.
    cache : Cache
        Passed to every task (``engine.parallel.warm`` on a pool).

    Returns
    -------
    dict
        ``status`` (``optimal``, ``no_valid_start`` or ``time_limit``: the multi-start reached
        ``solver.time_limit``, module docstring), ``starts``, ``best_start`` (index into
        ``runs``, None without a valid start), ``objective`` and ``x`` of the best start,
        ``runs``: one entry per start, as :func:`solve_start` returns it without ``x``
        (``status`` ``"task: <error>"`` when the task did not return), and with
        ``time_limit`` also ``time_limit``: ``seconds`` (the limit), ``starts_done`` (starts
        solved to the end, not stopped), ``starts`` and ``best_valid``.
    """
    problem = problem_from_doc(doc)
    deadline = time.time() + problem.time_limit
    items = [{**doc, "x0": x0.tolist(), "start": k, "deadline": deadline}
             for k, x0 in enumerate(start_points(problem, starts, seed))]
    failed = {"valid": False, "objective": None, "max_violation": None}
    runs: list[dict[str, Any]] = [
        r.value if r.ok else {"start": k, "status": f"task: {r.error}", **failed}
        for k, r in enumerate(map_fn(partial(solve_start, cache=cache), items))]
    valid = [r for r in runs if r["valid"]]
    best = min(valid, key=lambda r: float(r["objective"])) if valid else None
    timed_out = any(r.get("timed_out") for r in runs)
    out: dict[str, Any] = {
        "status": "time_limit" if timed_out else "optimal" if best else "no_valid_start",
        "starts": len(runs), "best_start": None if best is None else best["start"],
        "objective": None if best is None else best["objective"],
        "x": None if best is None else best["x"],
        "runs": [{k: v for k, v in r.items() if k != "x"} for r in runs]}
    if timed_out:
        out["time_limit"] = {"seconds": problem.time_limit,
                             "starts_done": sum(not r.get("timed_out") for r in runs),
                             "starts": len(runs), "best_valid": best is not None}
    return out


def solution_from_multistart(doc: dict[str, Any], result: dict[str, Any]
                             ) -> LayoutSolution | None:
    """The :class:`LayoutSolution` of the best start of a :func:`multistart` ``result``, None
    when no start was valid.

    Top plates, margins and the criterion (3.15) are re-derived in NumPy
    (:mod:`sim.layout.verify`) at the best start's end point; ``iterations`` and
    ``solver_status`` are the best start's, ``solve_seconds`` the sum over the starts (CPU
    seconds in the workers, not wall time), ``build_seconds`` 0 (each worker builds its own
    programme), ``starts`` one entry per start and ``extra["multistart"]`` names the best start.
    A multi-start stopped at its time limit gives status ``time_limit`` and
    ``extra["time_limit"]`` (as :func:`sim.layout.optimise.optimise` does).
    """
    if result.get("x") is None or result.get("best_start") is None:
        return None
    problem = problem_from_doc(doc)
    bases, pws, theta = unpack(problem, np.asarray(result["x"], dtype=float))
    margins = layout_margins(problem, bases, pws, theta)
    runs = list(result["runs"])
    best = runs[int(result["best_start"])]
    limit = result.get("time_limit")
    extra: dict[str, Any] = {"multistart": {"best_start": int(result["best_start"]),
                                            "starts": len(runs)}}
    if result.get("status") == "time_limit" and isinstance(limit, dict):
        extra["time_limit"] = dict(limit)
    return LayoutSolution(
        status="time_limit" if "time_limit" in extra else "optimal",
        objective=float(criterion(problem, bases, pws, theta)),
        iterations=int(best["iterations"]), build_seconds=0.0,
        solve_seconds=float(sum(r.get("seconds") or 0.0 for r in runs)),
        hexapod_names=[h.name for h in problem.hexapods],
        workpiece_names=[w.name for w in problem.workpieces], bases=bases, workpieces=pws,
        theta=theta, top_plates=pose_from_transform(top_plates(problem, bases, pws, theta)),
        margins=margins, max_violation=float(max_violation(margins)),
        starts=[{"status": r["status"], "iterations": r.get("iterations"),
                 "objective": r.get("objective"), "max_violation": r.get("max_violation"),
                 "seconds": r.get("seconds")} for r in runs],
        solver_status=str(best["status"]), extra=extra)


def solve_problem(item: dict[str, Any]) -> dict[str, Any]:
    """Task: one problem of a batch; ``item`` is its document plus ``starts`` and ``seed``
    (None: the problem's). Returns :meth:`LayoutSolution.to_dict`."""
    from .collision_solve import optimise_with_collisions

    solution = optimise_with_collisions(problem_from_doc(item), starts=item.get("starts"),
                                        seed=item.get("seed"))
    out: dict[str, Any] = solution.to_dict()
    return out


def solve_batch(problems: list[dict[str, Any]], *, map_fn: TaskMap) -> dict[str, Any]:
    """Solve a batch, one :func:`solve_problem` task per problem.

    Returns
    -------
    dict
        ``problems`` (count) and ``results[i]``: problem i's solution mapping, or
        ``{"error": ...}`` when its task did not return.
    """
    return {"problems": len(problems),
            "results": [r.value if r.ok else {"error": r.error}
                        for r in map_fn(solve_problem, problems)]}
