"""Solve the fixture layout programme (3.17) with (3.18)-(3.21): multi-start, statuses, binding.

Statuses:

* ``optimal`` -- IPOPT converged and the NumPy re-check (:mod:`sim.layout.verify`) finds every
  margin >= -``feasibility_tol``;
* ``infeasible`` -- no start converged and an elastic (L1 slack-penalised) re-solve from the
  least-violating start cannot bring the total violation below ``feasibility_tol``: the problem
  is (locally) infeasible, and ``binding`` names what cannot be met together -- every constraint
  still violated at the elastic optimum (hexapod, workpiece, leg, limit, excess in m or rad),
  followed by the variable bounds (3.19)-(3.21) that hold it there (non-zero multiplier);
* ``iteration_limit`` -- no start converged, but the problem is not shown infeasible (the
  elastic re-solve found a feasible point and a restart from it did not converge either), or
  IPOPT hit its iteration limit;
* ``time_limit`` -- the solve reached ``solver.time_limit`` (wall clock, from the start of
  :func:`optimise`; IPOPT is stopped mid-solve and the remaining starts are skipped): the
  layout is the best found until then (the best valid start, else the least-violating one)
  and ``extra["time_limit"]`` records the limit, the starts done and whether the kept layout
  is valid.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from skills.rotations import pose_from_transform

from .nlp import ConstraintBuilder, IterationHook, LayoutNLP, bound_labels, unpack
from .problem import LayoutProblem
from .solution import LayoutSolution, Status
from .start import start_points
from .verify import criterion, layout_margins, max_violation, top_plates, violations

FloatArray = NDArray[np.float64]

#: IPOPT return statuses of a converged solve (its end point still has to pass the re-check).
CONVERGED = frozenset({"Solve_Succeeded", "Solved_To_Acceptable_Level"})
_ITERATION = {"Maximum_Iterations_Exceeded", "Maximum_CpuTime_Exceeded",
              "Maximum_WallTime_Exceeded"}

#: ``on_start(phase, k, n)`` before each solve of :func:`optimise`: ``("start", k, K)`` for
#: start k of K, ``("elastic", i, n)`` for elastic re-solve i of at most n, ``("restart", 0,
#: 1)`` for the restart from the elastic point (progress of background jobs).
StartHook = Callable[[str, int, int], None]


def objective_and_margins(problem: LayoutProblem, x: FloatArray,
                          extra: Sequence[ConstraintBuilder] = ()
                          ) -> tuple[float, dict[str, float]]:
    """Criterion (3.15) and the smallest margin per group at the programme vector ``x``.

    Re-derived in NumPy (:mod:`sim.layout.verify`), with the ``verify`` margins of the extra
    constraint rows merged in.

    Parameters
    ----------
    problem : LayoutProblem
    x : ndarray, shape (6 (N + M) + M N,)
        Programme vector (:func:`sim.layout.nlp.pack`).
    extra : sequence of ConstraintBuilder
        Extra rows of the programme (e.g. the collision proxy of 3.22).

    Returns
    -------
    objective : float
    margins : dict of str to float
        Smallest slack per group (m or rad); negative where violated.
    """
    bases, pws, theta = unpack(problem, x)
    margins = layout_margins(problem, bases, pws, theta)
    for builder in extra:
        margins.update(builder.verify(problem, bases, pws, theta))
    return criterion(problem, bases, pws, theta), margins


def _binding(problem: LayoutProblem, nlp: LayoutNLP, elastic: dict[str, Any],
             tol: float) -> list[dict[str, Any]]:
    bases, pws, theta = unpack(problem, elastic["x"])
    out = violations(problem, bases, pws, theta, tol=tol)
    if not out:  # fall back on the slack labels (e.g. extra constraint rows)
        for k in np.flatnonzero(elastic["slack"] > tol):
            out.append({**nlp.labels[k], "value": None, "bound": None,
                        "excess": float(elastic["slack"][k])})
        out.sort(key=lambda e: -e["excess"])
    labels = bound_labels(problem)
    lam = elastic["lam_x"]
    x = elastic["x"]
    for k in np.argsort(-np.abs(lam)):
        if abs(lam[k]) < 1e-6 or nlp.lbx[k] == nlp.ubx[k]:
            continue  # inactive, or a locked DoF (part of the problem's definition)
        at = float(nlp.lbx[k] if abs(x[k] - nlp.lbx[k]) <= abs(x[k] - nlp.ubx[k])
                   else nlp.ubx[k])
        out.append({**labels[k], "value": float(x[k]), "bound": at, "excess": 0.0,
                    "multiplier": float(lam[k])})
    return out


def optimise(problem: LayoutProblem, *, starts: int | None = None, seed: int | None = None,
             extra_constraints: Sequence[ConstraintBuilder] = (),
             feasibility_tol: float = 1e-8, expand: bool | None = None,
             ipopt_options: dict[str, Any] | None = None,
             progress: Callable[[str], None] | None = None,
             nlp: LayoutNLP | None = None,
             on_iteration: IterationHook | None = None,
             on_start: StartHook | None = None,
             deadline: float | None = None) -> LayoutSolution:
    """Compute the fixture layout: bases p_b,i, workpiece poses p_w,j and cone angles theta_ij.

    Parameters
    ----------
    problem : LayoutProblem
    starts : int, optional
        Number of starts K (default ``problem.starts``), drawn by
        :func:`sim.layout.start.start_points`: start 0 is the thesis's guess (4.2), the others
        perturb it. The best valid result (lowest criterion; the first on ties) wins.
    seed : int, optional
        Seed of the multi-start rng (default ``problem.seed``).
    extra_constraints : sequence of ConstraintBuilder
        Extra rows, e.g. the collision proxy of 3.22; their ``verify`` margins are merged in.
    feasibility_tol : float
        Largest margin violation (m or rad) of a valid layout.
    expand : bool or None
        Expand the CasADi graph to SX (see :class:`LayoutNLP`; default: when no extra rows).
    ipopt_options : dict, optional
        IPOPT option overrides.
    progress : callable, optional
        Called with one-line progress messages (e.g. printed to stderr).
    nlp : LayoutNLP, optional
        A programme already built for this problem (reuse across calls).
    on_iteration : IterationHook, optional
        Per-IPOPT-iteration hook ``(iteration, objective, violation) -> stop`` of the programme
        built here (see :class:`LayoutNLP`); ignored when ``nlp`` is given.
    on_start : StartHook, optional
        Called before each solve (:data:`StartHook`): which start, elastic re-solve or restart
        the iterations that follow belong to.
    deadline : float, optional
        ``time.monotonic()`` at which to stop (default: now + ``problem.time_limit``); the
        collision rounds pass one deadline to all their solves.

    Returns
    -------
    LayoutSolution
    """
    say = progress or (lambda _msg: None)
    begin = on_start or (lambda _phase, _k, _n: None)
    n_starts = problem.starts if starts is None else int(starts)
    if n_starts < 1:
        raise ValueError(f"Expected starts >= 1, got {n_starts}")
    stop_at = time.monotonic() + problem.time_limit if deadline is None else deadline
    if nlp is None:
        say(f"building the programme ({problem.n_workpieces} workpieces x "
            f"{problem.n_hexapods} hexapods)")
        nlp = LayoutNLP(problem, extra_constraints, expand=expand, ipopt_options=ipopt_options,
                        on_iteration=on_iteration)
    build_seconds = nlp.build_seconds
    say(f"built in {build_seconds:.3f} s: {nlp.n_x} variables, {nlp.n_rows} rows")
    t_solve = time.perf_counter()
    runs: list[dict[str, Any]] = []
    timed_out = False
    for k, x0 in enumerate(start_points(problem, n_starts, seed)):
        if k > 0 and time.monotonic() > stop_at:
            timed_out = True
            break
        begin("start", k, n_starts)
        res = nlp.solve(x0, deadline=stop_at)
        timed_out = timed_out or bool(res.get("timed_out"))
        obj, margins = objective_and_margins(problem, res["x"], nlp.extra_constraints)
        res.update(objective=obj, margins=margins, max_violation=max_violation(margins), x0=x0)
        res["valid"] = res["return_status"] in CONVERGED and \
            res["max_violation"] <= feasibility_tol
        runs.append(res)
        say(f"start {k + 1}/{n_starts}: {res['return_status']}, {res['iterations']} it, "
            f"f = {obj:.6g}, max violation {res['max_violation']:.2e}, "
            f"{res['seconds']:.3f} s")
    valid = [r for r in runs if r["valid"]]
    binding: list[dict[str, Any]] = []
    status: Status
    if timed_out:
        best = min(valid, key=lambda r: r["objective"]) if valid else \
            min(runs, key=lambda r: r["max_violation"])
        status = "time_limit"
        say(f"time limit of {problem.time_limit:g} s reached after {len(runs)}/{n_starts} "
            f"start(s); keeping the best {'valid ' if valid else ''}layout found so far")
    elif valid:
        best = min(valid, key=lambda r: r["objective"])
        status = "optimal"
    else:
        best = min(runs, key=lambda r: r["max_violation"])
        status = "iteration_limit"
        if best["return_status"] not in _ITERATION or best["max_violation"] > feasibility_tol:
            say("no start converged to a valid layout; elastic re-solve to name the binding "
                "constraints")
            # from the start and from the end point of the least-violating run; IPOPT can stall
            # on the elastic programme when started at an infeasible end point
            begin("elastic", 0, 2)
            tries = [nlp.elastic_solve(best["x0"])]
            if tries[0]["return_status"] not in CONVERGED and time.monotonic() < stop_at:
                begin("elastic", 1, 2)
                tries.append(nlp.elastic_solve(best["x"]))
            el = min(tries, key=lambda e: (e["return_status"] not in CONVERGED,
                                           float(np.sum(e["slack"]))))
            total = float(np.sum(el["slack"]))
            el_obj, el_margins = objective_and_margins(problem, el["x"], nlp.extra_constraints)
            el_viol = max_violation(el_margins)
            say(f"elastic: {el['return_status']}, total slack {total:.3e}, "
                f"max violation {el_viol:.3e}")
            if time.monotonic() > stop_at:
                status = "time_limit"
                say(f"time limit of {problem.time_limit:g} s reached during the elastic "
                    "re-solve")
            elif el_viol > feasibility_tol and total > feasibility_tol:
                status = "infeasible"
                binding = _binding(problem, nlp, el, tol=max(feasibility_tol, 1e-7))
                best = {**best, "x": el["x"], "objective": el_obj, "margins": el_margins,
                        "max_violation": el_viol,
                        "return_status": best["return_status"]}
            else:
                begin("restart", 0, 1)
                res = nlp.solve(el["x"], deadline=stop_at)
                obj, margins = objective_and_margins(problem, res["x"], nlp.extra_constraints)
                viol = max_violation(margins)
                say(f"restart from the elastic point: {res['return_status']}, "
                    f"max violation {viol:.2e}")
                if res.get("timed_out"):
                    status = "time_limit"
                if res["return_status"] in CONVERGED and viol <= feasibility_tol:
                    status = "optimal"
                    res.update(objective=obj, margins=margins, max_violation=viol, valid=True)
                    best = res
                    runs.append(res)
    solve_seconds = time.perf_counter() - t_solve
    bases, pws, theta = unpack(problem, best["x"])
    tops = pose_from_transform(top_plates(problem, bases, pws, theta))
    return LayoutSolution(
        status=status, objective=float(best["objective"]),
        iterations=int(best["iterations"]), build_seconds=build_seconds,
        solve_seconds=solve_seconds, hexapod_names=[h.name for h in problem.hexapods],
        workpiece_names=[w.name for w in problem.workpieces], bases=bases, workpieces=pws,
        theta=theta, top_plates=tops, margins=dict(best["margins"]),
        max_violation=float(best["max_violation"]), binding=binding,
        starts=[{"status": r["return_status"], "iterations": r["iterations"],
                 "objective": r["objective"], "max_violation": r["max_violation"],
                 "seconds": r["seconds"]} for r in runs],
        solver_status=str(best["return_status"]),
        extra={} if status != "time_limit" else {"time_limit": {
            "seconds": problem.time_limit, "starts_done": len(runs), "starts": n_starts,
            "best_valid": bool(best.get("valid"))}})
