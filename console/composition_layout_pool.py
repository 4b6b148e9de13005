"""Layout multi-start and batches on a task pool (:mod:`engine.parallel`), and their job kinds.

* Multi-start (best of K, thesis 3.1/4.2): the K start points are those
  :func:`sim.layout.optimise.optimise` solves (:func:`sim.layout.start.start_points`), and each
  start is solved as an independent pool task (IPOPT from that point; the programme is built
  once per worker process and kept warm). The best valid start (least objective, the first
  on ties) is therefore the one the serial multi-start with the same seed picks. Problems with
  collision constraints (3.22) need the serial rounds of
  :func:`~sim.layout.collision_solve.optimise_with_collisions`: use a batch for those.
* Batch: one task per problem, each :func:`optimise_with_collisions` with its own starts/seed.

Job kinds ``"layout_multistart"`` (params ``problem``, ``source``, ``starts``, ``seed``,
``cluster``, ``workers``; the result carries the best start's layout as ``solution``) and
``"layout_batch"`` (params ``problems``: a list of
``{problem, source, starts, seed}``, ``cluster``, ``workers``); progress one record per task.
"""

from __future__ import annotations

import hashlib
import json
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from engine.jobs import JobContext, JobKind
from engine.parallel import Result, TaskPool, make_pool, warm
from sim.layout.problem import LayoutProblem, problem_from_dict

__all__ = ["LAYOUT_BATCH", "LAYOUT_MULTISTART", "multistart", "multistart_points",
           "solve_batch"]


def _problem(d: dict[str, Any]) -> LayoutProblem:
    source = d.get("source")
    return problem_from_dict(d["problem"], source=Path(source) if source else None)


def multistart_points(problem: LayoutProblem, starts: int, seed: int | None) -> list[list[float]]:
    """The K start vectors of the serial multi-start (:func:`sim.layout.start.start_points`)."""
    from sim.layout.start import start_points

    return [x0.tolist() for x0 in start_points(problem, starts, seed)]


def solve_start(item: dict[str, Any]) -> dict[str, Any]:
    """Pool task: solve the layout programme from one start point."""
    from sim.layout.nlp import LayoutNLP
    from sim.layout.optimise import CONVERGED, objective_and_margins
    from sim.layout.verify import max_violation

    key = "layout-nlp-" + hashlib.sha1(json.dumps(item["problem"], sort_keys=True,
                                                  default=str).encode()).hexdigest()
    problem = warm(key + "-problem", lambda: _problem(item))
    nlp = warm(key, lambda: LayoutNLP(problem))
    res = nlp.solve(np.asarray(item["x0"], dtype=float))
    obj, margins = objective_and_margins(problem, res["x"], nlp.extra_constraints)
    viol = max_violation(margins)
    return {"start": item["start"], "status": res["return_status"],
            "iterations": int(res["iterations"]), "objective": float(obj),
            "max_violation": float(viol), "seconds": float(res["seconds"]),
            "valid": bool(res["return_status"] in CONVERGED and viol <= 1e-8),
            "x": np.asarray(res["x"], dtype=float).tolist()}


def multistart(problem_doc: dict[str, Any], *, starts: int, seed: int | None = None,
               pool: TaskPool | None = None, cluster: str | None = None,
               workers: int | None = None, on_result: Callable[[Result], None] | None = None,
               cancel: threading.Event | None = None) -> dict[str, Any]:
    """Best of ``starts`` starts in parallel; ``problem_doc`` = ``{problem, source}``."""
    problem = _problem(problem_doc)
    points = multistart_points(problem, starts, seed)
    items = [{**problem_doc, "x0": x0, "start": k} for k, x0 in enumerate(points)]
    the_pool = pool or make_pool(cluster, workers)
    try:
        results = the_pool.map(solve_start, items, on_result=on_result, cancel=cancel)
    finally:
        if pool is None:
            the_pool.close()
    failed = {"valid": False, "objective": None, "max_violation": None}
    runs: list[dict[str, Any]] = [
        r.value if r.ok else {"start": r.index, "status": f"task: {r.error}", **failed}
        for r in results]
    valid = [r for r in runs if r["valid"]]
    best = min(valid, key=lambda r: float(r["objective"])) if valid else None
    return {"status": "optimal" if best else "no_valid_start", "starts": len(runs),
            "best_start": None if best is None else best["start"],
            "objective": None if best is None else best["objective"],
            "x": None if best is None else best["x"],
            "runs": [{k: v for k, v in r.items() if k != "x"} for r in runs]}


def solve_problem(item: dict[str, Any]) -> dict[str, Any]:
    """Pool task: one problem of a batch, :func:`optimise_with_collisions`."""
    from sim.layout.collision_solve import optimise_with_collisions

    sol = optimise_with_collisions(_problem(item), starts=item.get("starts"),
                                   seed=item.get("seed"))
    out: dict[str, Any] = sol.to_dict()
    return out


def solve_batch(problems: list[dict[str, Any]], *, pool: TaskPool | None = None,
                cluster: str | None = None, workers: int | None = None,
                on_result: Callable[[Result], None] | None = None,
                cancel: threading.Event | None = None) -> dict[str, Any]:
    """Solve a batch of problems in parallel; ``results[i]`` the solution dict or an error."""
    the_pool = pool or make_pool(cluster, workers)
    try:
        results = the_pool.map(solve_problem, problems, on_result=on_result, cancel=cancel)
    finally:
        if pool is None:
            the_pool.close()
    return {"problems": len(problems),
            "results": [r.value if r.ok else {"error": r.error} for r in results]}


def _progress(ctx: JobContext, n: int, what: str, cancel: threading.Event
              ) -> Callable[[Result], None]:
    done = [0]

    def on_result(r: Result) -> None:
        done[0] += 1
        v = r.value if r.ok and isinstance(r.value, dict) else {}
        ctx.report(iteration=done[0], objective=v.get("objective"),
                   message=f"{what} {r.index + 1}/{n}: {v.get('status', r.error)}",
                   fraction=min(done[0] / n, 0.99), check=False)
        if ctx.should_stop():
            cancel.set()

    return on_result


def run_layout_multistart(ctx: JobContext) -> dict[str, Any]:
    """Runner of ``"layout_multistart"`` jobs."""
    p = ctx.params
    starts = int(p.get("starts") or _problem(p).starts)
    cancel = threading.Event()
    ctx.report(message=f"layout multi-start: {starts} starts", fraction=0.0)
    out = multistart({"problem": p["problem"], "source": p.get("source")}, starts=starts,
                     seed=p.get("seed"), cluster=p.get("cluster"), workers=p.get("workers"),
                     on_result=_progress(ctx, starts, "start", cancel), cancel=cancel)
    ctx.check()
    from .composition_layout_multi import solution_from_multistart

    # the best start as a full layout solution: what the Jobs screen shows, plots and accepts
    sol = solution_from_multistart({"problem": p["problem"], "source": p.get("source")}, out)
    out["solution"] = None if sol is None else sol.to_dict()
    ctx.report(message=f"done: {out['status']}", fraction=1.0)
    return out


def run_layout_batch(ctx: JobContext) -> dict[str, Any]:
    """Runner of ``"layout_batch"`` jobs."""
    p = ctx.params
    problems = list(p["problems"])
    cancel = threading.Event()
    ctx.report(message=f"layout batch: {len(problems)} problems", fraction=0.0)
    out = solve_batch(problems, cluster=p.get("cluster"), workers=p.get("workers"),
                      on_result=_progress(ctx, len(problems), "problem", cancel), cancel=cancel)
    ctx.check()
    ctx.report(message="done", fraction=1.0)
    return out


#: The ``"layout_multistart"`` job kind.
LAYOUT_MULTISTART = JobKind("layout_multistart", run_layout_multistart,
                            lambda r: {k: r.get(k) for k in ("status", "starts", "best_start",
                                                             "objective")},
                            "layout best of K starts on the task pool")
#: The ``"layout_batch"`` job kind.
LAYOUT_BATCH = JobKind("layout_batch", run_layout_batch,
                       lambda r: {"problems": r.get("problems")},
                       "a batch of layout problems on the task pool")
