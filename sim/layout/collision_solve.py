"""Layout optimisation with collision constraints (3.22) by an active set of couples.

A proxy row for every (hexapod part, workpiece piece) couple would make each IPOPT iteration
pay for hundreds of far-apart couples. The thesis's problem (4.2.3) is instead solved in rounds:

1. solve without collision rows (the plain programme (3.17)-(3.21), a few tens of ms);
2. measure every couple exactly with FCL at that layout; couples closer than
   ``activation_distance`` (default 0.05 m) become active;
3. re-solve with the smooth conservative rows of the active couples
   (:mod:`sim.layout.collision_proxy`) and measure again; newly close couples join the set;
4. stop when no new couple comes closer than the activation distance (or after
   ``max_rounds``, or at ``solver.time_limit``: all rounds share one deadline, and a round cut
   by it ends the solve with status ``time_limit``). The reported clearance is always the
   exact FCL one.

Because every proxy row is a lower bound of the true distance, a converged round has exact
clearance >= Delta on all active couples; the inactive ones are checked exactly, too.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from .collision_proxy import CollisionProxy, proxy_couples
from .collisions import PART_NAMES
from .geometry_shapes import pieces_from_workpiece
from .optimise import optimise

#: Couples closer than this (m) at a round's layout get proxy rows in the next round.
DEFAULT_ACTIVATION_DISTANCE = 0.05


def optimise_with_collisions(problem: Any, *, starts: int | None = None, seed: int | None = None,
                             activation_distance: float = DEFAULT_ACTIVATION_DISTANCE,
                             max_rounds: int = 4,
                             progress: Callable[[str], None] | None = None,
                             **kwargs: Any) -> Any:
    """Solve the layout programme with collision constraints (3.22); see the module docstring.

    Parameters
    ----------
    problem : LayoutProblem
        With ``constraints.collisions`` (``min_distance`` Delta and the proxy options of
        :mod:`sim.layout.collision_proxy`); without it this is :func:`optimise`.
    starts, seed : int, optional
        Multi-start settings passed to :func:`sim.layout.optimise.optimise` every round.
    activation_distance : float, optional
        Couples closer than this (m) get proxy rows.
    max_rounds : int, optional
        Largest number of collision rounds after the plain solve.
    progress : callable, optional
        One-line progress messages.
    **kwargs
        Passed on to :func:`optimise` (``feasibility_tol``, ``ipopt_options``, ...).

    Returns
    -------
    LayoutSolution
        ``build_seconds`` and ``solve_seconds`` summed over all rounds; ``iterations`` of the
        last round; ``min_clearance`` the exact FCL clearance (m); ``extra["collisions"]`` the
        rounds, active couples, Delta and the closest pairs.
    """
    say = progress or (lambda _msg: None)
    if getattr(problem, "collisions", None) is None:
        return optimise(problem, starts=starts, seed=seed, progress=progress, **kwargs)
    if not np.isfinite(activation_distance) or activation_distance <= 0.0:
        raise ValueError(f"Expected activation_distance > 0 m, got {activation_distance!r}")
    t0 = time.perf_counter()
    kwargs.setdefault("deadline", time.monotonic() + problem.time_limit)
    pieces = [pieces_from_workpiece(w) for w in problem.workpieces]
    proxy = CollisionProxy(problem, pieces, couples=[])
    every = proxy_couples(problem, pieces, proxy.options["attach_tolerance"])
    names = {c: (problem.workpieces[c[0]].name, problem.hexapods[c[1]].name, PART_NAMES[c[2]],
                 pieces[c[0]][c[3]].name) for c in every}
    active: set[tuple[int, int, int, int]] = set()
    build = solve = 0.0
    history = []
    solution = None
    for rnd in range(max_rounds + 1):
        proxy = CollisionProxy(problem, pieces, couples=sorted(active),
                               margin_over="constrained")
        extra = [proxy] if active else []
        solution = optimise(problem, starts=starts, seed=seed, extra_constraints=extra,
                            progress=progress, **kwargs)
        build += solution.build_seconds
        solve += solution.solve_seconds
        report = proxy.report(problem, solution.bases, solution.workpieces, solution.theta)
        dist = {(p.workpiece, p.hexapod, p.part, p.piece): p.distance
                for p in report.pair_distances}
        new = {c for c in every if c not in active and dist.get(names[c], np.inf)
               < activation_distance}
        history.append({"round": rnd, "active": len(active), "new": len(new),
                        "status": solution.status, "iterations": solution.iterations,
                        "min_clearance": report.min_clearance,
                        "seconds": solution.build_seconds + solution.solve_seconds})
        say(f"collision round {rnd}: {len(active)} active couples, {solution.status}, exact "
            f"clearance {report.min_clearance * 1000:.2f} mm, {len(new)} new close couples")
        if solution.status in ("infeasible", "time_limit") or not new or (
                rnd > 0 and report.min_clearance >= proxy.min_distance
                and min(dist[names[c]] for c in new) > 0.5 * activation_distance):
            break
        active |= new
    assert solution is not None  # the loop runs at least once
    report = proxy.last_report
    solution.build_seconds, solution.solve_seconds = build, solve
    solution.min_clearance = float(report.min_clearance)
    margin = float(report.min_clearance - proxy.min_distance) if report.pair_distances else \
        float("inf")
    solution.margins["collision"] = margin
    solution.max_violation = max(solution.max_violation, max(0.0, -margin))
    if report.violations and solution.status == "optimal":
        solution.status = "iteration_limit"
        solution.binding = [{"hexapod": p.hexapod, "workpiece": p.workpiece,
                             "leg": int(p.part[3:]) if p.part.startswith("leg") else None,
                             "limit": "collision", "part": p.part, "piece": p.piece,
                             "value": p.distance, "bound": proxy.min_distance,
                             "excess": proxy.min_distance - p.distance}
                            for p in report.violations]
    solution.extra["collisions"] = {
        "min_distance": proxy.min_distance, "min_clearance": float(report.min_clearance),
        "rounds": history, "active_couples": len(active), "all_couples": len(every),
        "activation_distance": activation_distance,
        "closest": [p.to_dict() for p in report.pair_distances[:5]],
        "violations": [p.describe() for p in report.violations],
        "wall_seconds": time.perf_counter() - t0,
    }
    return solution
