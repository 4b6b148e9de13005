"""Composition root of ``cell layout multistart`` and ``cell layout batch``: job parameters
and the solution file of a parallel multi-start (the command module never imports :mod:`sim`).

The runners themselves are :func:`console.composition_layout_pool.multistart` and
:func:`~console.composition_layout_pool.solve_batch` (job kinds ``"layout_multistart"`` and
``"layout_batch"``); this module checks the input once, at the boundary (fail at submit, not in
the worker), and turns the best start of a multi-start into a :class:`LayoutSolution` file that
``cell layout check`` and ``cell layout plan`` read.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from engine.errors import BadInput
from sim.layout.errors import LayoutError
from sim.layout.problem import problem_from_dict
from sim.layout.solution import LayoutSolution

from .composition_jobs import layout_params

__all__ = ["LayoutSolution", "batch_params", "multistart_params", "solution_from_multistart",
           "solution_json"]


def _check_pool_options(seed: int | None, workers: int | None) -> None:
    if seed is not None and seed < 0:
        raise BadInput(f"Expected --seed >= 0, got {seed}")
    if workers is not None and workers < 1:
        raise BadInput(f"Expected --workers >= 1, got {workers}")


def multistart_params(path: str | Path, *, starts: int | None = None, seed: int | None = None,
                      cluster: str | None = None, workers: int | None = None
                      ) -> tuple[dict[str, Any], str]:
    """Parameters of a ``"layout_multistart"`` job (also what the command runs) and its label.

    ``starts`` defaults to the problem file's ``starts`` (so the job and the direct run draw
    the same K start points); ``cluster``/``workers`` are stored so that ``cell worker`` runs
    the job on the same pool.

    Raises
    ------
    BadInput
        The file is unreadable or not a valid problem, ``starts < 1``, ``seed < 0``,
        ``workers < 1``, or the problem has collision constraints (3.22): their serial rounds
        (:func:`sim.layout.collision_solve.optimise_with_collisions`) do not split into
        independent starts -- use ``cell layout batch`` or ``cell layout solve``.
    """
    _check_pool_options(seed, workers)
    params, label = layout_params(path, starts=starts, seed=seed)
    problem = problem_from_dict(params["problem"], source=Path(params["source"]))
    if problem.collisions is not None:
        raise BadInput(f"{params['source']}: has collision constraints (3.22), which the "
                       "parallel multi-start does not handle; use `cell layout batch` or "
                       "`cell layout solve` for this problem")
    params["starts"] = int(starts if starts is not None else problem.starts)
    params.update(cluster=cluster or None, workers=workers)
    return params, label


def batch_params(paths: Sequence[str | Path], *, starts: int | None = None,
                 seed: int | None = None, cluster: str | None = None,
                 workers: int | None = None) -> tuple[dict[str, Any], str]:
    """Parameters of a ``"layout_batch"`` job (every problem checked now) and its label.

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


def solution_from_multistart(params: dict[str, Any], doc: dict[str, Any]
                             ) -> LayoutSolution | None:
    """The :class:`LayoutSolution` of the best start of a multi-start result ``doc``
    (:func:`console.composition_layout_pool.multistart`), None when no start was valid.

    Top plates, margins and the criterion (3.15) are re-derived in NumPy
    (:mod:`sim.layout.verify`) at the best start's end point; ``iterations`` and
    ``solver_status`` are the best start's, ``solve_seconds`` the sum over the starts (CPU
    seconds in the workers, not wall time), ``build_seconds`` 0 (each worker builds its own
    programme), ``starts`` one entry per start and ``extra.multistart`` names the best start.
    """
    if doc.get("x") is None or doc.get("best_start") is None:
        return None
    from sim.layout.nlp import unpack
    from sim.layout.verify import criterion, layout_margins, max_violation, top_plates
    from skills.rotations import pose_from_transform

    problem = problem_from_dict(params["problem"],
                                source=Path(params["source"]) if params.get("source") else None)
    bases, pws, theta = unpack(problem, np.asarray(doc["x"], dtype=float))
    margins = layout_margins(problem, bases, pws, theta)
    runs = list(doc["runs"])
    best = runs[int(doc["best_start"])]
    solution = LayoutSolution(
        status="optimal", objective=float(criterion(problem, bases, pws, theta)),
        iterations=int(best["iterations"]), build_seconds=0.0,
        solve_seconds=float(sum(r.get("seconds") or 0.0 for r in runs)),
        hexapod_names=[h.name for h in problem.hexapods],
        workpiece_names=[w.name for w in problem.workpieces], bases=bases, workpieces=pws,
        theta=theta, top_plates=pose_from_transform(top_plates(problem, bases, pws, theta)),
        margins=margins, max_violation=float(max_violation(margins)),
        starts=[{"status": r["status"], "iterations": r.get("iterations"),
                 "objective": r.get("objective"), "max_violation": r.get("max_violation"),
                 "seconds": r.get("seconds")} for r in runs],
        solver_status=str(best["status"]),
        extra={"multistart": {"best_start": int(doc["best_start"]), "starts": len(runs)}})
    return solution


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
