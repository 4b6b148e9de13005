"""Hexapod reconfiguration plans of the simulated cell's installed fixture layout (3.23).

The installed layout is the scene's (``hexapods.solution`` of ``cell.yaml``): its problem, its
solution and where it sits in the world (``layout2world``). A plan goes from the workpiece the
top plates hold now to another one of the layout, via the neutral pose T0
(:func:`sim.layout.paths.plan_reconfiguration`), and is given in the world frame, ready for
:func:`engine.programs.reconfigure_hexapods`. Another solution file may be planned with, as
long as its bases are the installed ones (within :data:`BASE_TOLERANCE`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from engine.capabilities import HexapodRoutes
from engine.errors import BadInput
from sim.conventions import pose7_from_transform, transform_from_pose7
from sim.layout.paths import ReconfigurationPlan, plan_reconfiguration
from sim.layout.solution import LayoutSolution, load_solution

from .scene import Scene

FloatArray = NDArray[np.float64]

#: How far the bases of a given solution may be from the installed ones [m].
BASE_TOLERANCE = 1e-3


def _plan(scene: Scene, solution: LayoutSolution, start: str, goal: str
          ) -> ReconfigurationPlan:
    try:
        return plan_reconfiguration(scene.problem, solution, start, goal)
    except ValueError as exc:
        raise BadInput(f"no reconfiguration {start} -> {goal}: {exc}; the layout has "
                       f"{solution.workpiece_names}") from None


def _world(scene: Scene, poses_layout: FloatArray) -> FloatArray:
    """Poses (K, 7) in the layout frame -> the world frame."""
    return np.array([pose7_from_transform(scene.layout2world @ transform_from_pose7(p))
                     for p in poses_layout])


def base_offset(scene: Scene, solution: LayoutSolution) -> float:
    """Largest distance [m] of ``solution``'s hexapod bases from the installed ones."""
    return float(np.max(np.abs(np.asarray(solution.bases)[:, :3]
                               - np.asarray(scene.solution.bases)[:, :3])))


def plan_hexapods(scene: Scene, current: str, goal: str,
                  solution_path: Path | None = None) -> HexapodRoutes:
    """Top-plate trajectories (world frame) from workpiece ``current`` to ``goal`` (3.23).

    Parameters
    ----------
    scene : Scene
        The installed layout.
    current, goal : str
        The workpiece the plates hold now and the one to plan for.
    solution_path : Path, optional
        A layout solution file to plan with instead of the installed one; its hexapods and
        bases must be the installed ones.

    Raises
    ------
    BadInput
        When the solution's hexapods or bases are not the installed ones, ``goal`` is not in
        it, or some hexapod has no valid route (naming it and the reason).
    """
    solution = scene.solution if solution_path is None else load_solution(solution_path)
    if solution.hexapod_names != scene.solution.hexapod_names:
        raise BadInput(f"{solution_path}: hexapods {solution.hexapod_names} differ from the "
                       f"installed ones {scene.solution.hexapod_names}")
    offset = base_offset(scene, solution)
    if offset > BASE_TOLERANCE:
        raise BadInput(f"{solution_path}: its hexapod bases are up to {offset * 1000:.1f} mm "
                       f"from the installed ones; install the hexapods of this layout first "
                       f"(`cell layout accept JOB` for a job's layout)")
    if goal not in solution.workpiece_names:
        raise BadInput(f"workpiece {goal!r} is not in the solution; it has "
                       f"{solution.workpiece_names}")
    if current == goal:
        return HexapodRoutes(current, goal, {}, {}, {}, offset, BASE_TOLERANCE)
    rp = _plan(scene, solution, current, goal)
    if rp.status != "ok":
        raise BadInput(f"no valid reconfiguration path {current} -> {goal}: {rp.reason}")
    plan: dict[str, tuple[FloatArray, FloatArray]] = {}
    routes: dict[str, str] = {}
    margins: dict[str, float] = {}
    for hp in rp.hexapods:
        if hp.chosen is None:
            raise BadInput(f"{hp.hexapod}: no valid reconfiguration route")
        plan[hp.hexapod] = (np.asarray(hp.chosen.times, dtype=np.float64),
                            _world(scene, hp.poses_world()))
        routes[hp.hexapod] = hp.chosen.name
        margins[hp.hexapod] = min(hp.chosen.margins.values())
    return HexapodRoutes(current, goal, plan, routes, margins, offset, BASE_TOLERANCE)


def plan_document(scene: Scene, start: str, goal: str) -> dict[str, Any]:
    """The plan ``start`` -> ``goal`` of the installed layout as plain JSON
    (:meth:`ReconfigurationPlan.to_dict`, also when refused), each valid route's poses also in
    the world frame (``poses_world``); raises BadInput for a workpiece the layout lacks."""
    rp = _plan(scene, scene.solution, start, goal)
    doc = rp.to_dict()
    for hp, out in zip(rp.hexapods, doc["hexapods"], strict=True):
        if hp.chosen is not None:
            out["poses_world"] = _world(scene, hp.poses_world()).tolist()
    return doc
