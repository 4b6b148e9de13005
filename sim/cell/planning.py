"""Hexapod reconfiguration plans of the simulated cell's installed fixture layout (3.23).

The installed layout is the scene's (``hexapods.solution`` of ``cell.yaml``, or the accepted
layout): its problem, its solution and where it sits in the world (``layout2world``). A plan is
computed when it is needed, from the **measured** top plates (wherever an interruption left
them) via the neutral pose T0 to a workpiece's layout pose
(:func:`sim.layout.paths.plan_from_top_plates`), and is given in the world frame, ready for
:func:`engine.programs.reconfigure_hexapods`. Another solution file may be planned with, as
long as its bases are the installed ones (within :data:`BASE_TOLERANCE`).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from engine.capabilities import HexapodRoutes
from engine.errors import BadInput
from sim.conventions import pose7_from_transform, transform_from_pose7
from sim.hexapod.geometry import neutral_top2base
from sim.layout.paths import (
    MIN_SAMPLES_PER_SEGMENT,
    ReconfigurationPlan,
    check_route,
    plan_from_top_plates,
    plan_hexapod,
    plan_reconfiguration,
)
from sim.layout.solution import LayoutSolution, load_solution

from .scene import Scene

FloatArray = NDArray[np.float64]

#: How far the bases of a given solution may be from the installed ones [m].
BASE_TOLERANCE = 1e-3
#: Position [m] and angle [rad] within which a top plate counts as at a layout pose (tighter
#: than the reconfiguration's own final-error check, 2 mm / 0.01 rad).
AT_POSE = (1e-3, 0.005)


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


def layout_poses(scene: Scene) -> dict[str, dict[str, FloatArray]]:
    """Every workpiece's top-plate pose of every hexapod in the world frame (7,), from the
    installed layout (3.9): ``{workpiece: {hexapod: pose}}``."""
    names = scene.solution.workpiece_names
    return {w: {hb.name: pose7_from_transform(hb.base2world @ scene.tops[j, i])
                for i, hb in enumerate(scene.hexapods)}
            for j, w in enumerate(names)}


def _layout_at(scene: Scene, measured: Mapping[str, FloatArray]) -> str:
    """The workpiece whose layout every plate is at (within :data:`AT_POSE`), else ""."""
    for w, poses in layout_poses(scene).items():
        if all(_near(measured[n], p) for n, p in poses.items()):
            return w
    return ""


def _near(a: FloatArray, b: FloatArray) -> bool:
    Ta, Tb = transform_from_pose7(a), transform_from_pose7(b)
    d = float(np.linalg.norm(Ta[:3, 3] - Tb[:3, 3]))
    cos = (float(np.trace(Ta[:3, :3].T @ Tb[:3, :3])) - 1.0) / 2.0
    return d <= AT_POSE[0] and float(np.arccos(np.clip(cos, -1.0, 1.0))) <= AT_POSE[1]


def plan_hexapods(scene: Scene, measured: Mapping[str, FloatArray], goal: str,
                  solution_path: Path | None = None) -> HexapodRoutes:
    """Top-plate trajectories (world frame) from the **measured** plates to ``goal`` (3.23).

    Each route starts where its plate is now (``measured``, e.g. between two layouts after a
    preempt), goes through the neutral pose T0 (3.14) to the goal workpiece's layout pose and
    is verified densely (:func:`sim.layout.paths.plan_from_top_plates`). A plate already at its
    goal pose (within :data:`AT_POSE`) is left where it is.

    Parameters
    ----------
    scene : Scene
        The installed layout.
    measured : mapping of str to ndarray
        Each hexapod's top-plate pose now (7,), world frame.
    goal : str
        The workpiece to plan for.
    solution_path : Path, optional
        A layout solution file to plan with instead of the installed one; its hexapods and
        bases must be the installed ones.

    Returns
    -------
    HexapodRoutes
        ``start`` is the workpiece whose layout the plates were at, or "" when they were
        between layouts.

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
                       f"from the installed ones; accept this layout first (`cell layout "
                       f"accept JOB` for a job's layout) and plan with the installed one")
    if goal not in solution.workpiece_names:
        raise BadInput(f"workpiece {goal!r} is not in the layout; it has "
                       f"{solution.workpiece_names}")
    start = _layout_at(scene, measured)
    j = solution.workpiece_names.index(goal)
    goals = {hb.name: pose7_from_transform(hb.base2world @ scene.tops[j, i])
             for i, hb in enumerate(scene.hexapods)}
    if all(_near(measured[n], p) for n, p in goals.items()):
        return HexapodRoutes(start, goal, {}, {}, {}, offset, BASE_TOLERANCE)
    now = [np.linalg.inv(hb.base2world) @ transform_from_pose7(measured[hb.name])
           for hb in scene.hexapods]
    try:
        rp = plan_from_top_plates(scene.problem, solution, now, goal,
                                  from_name=start or "measured")
    except ValueError as exc:
        raise BadInput(f"no reconfiguration to {goal}: {exc}") from None
    if rp.status != "ok":
        raise BadInput(f"no valid reconfiguration path to {goal} from where the top plates "
                       f"are: {rp.reason}")
    plan: dict[str, tuple[FloatArray, FloatArray]] = {}
    routes: dict[str, str] = {}
    margins: dict[str, float] = {}
    for hp in rp.hexapods:
        if _near(measured[hp.hexapod], goals[hp.hexapod]):
            continue
        if hp.chosen is None:
            raise BadInput(f"{hp.hexapod}: no valid reconfiguration route")
        plan[hp.hexapod] = (np.asarray(hp.chosen.times, dtype=np.float64),
                            _world(scene, hp.poses_world()))
        routes[hp.hexapod] = hp.chosen.name
        margins[hp.hexapod] = min(hp.chosen.margins.values())
    return HexapodRoutes(start, goal, plan, routes, margins, offset, BASE_TOLERANCE)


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


#: Duration [s] of a taught plate move per 10 mm or 0.1 rad, and at least MIN_PLATE_SECONDS.
PLATE_SECONDS_PER_STEP = 1.0
MIN_PLATE_SECONDS = 2.0


def plan_plate(scene: Scene, name: str, measured: FloatArray, goal: FloatArray
               ) -> HexapodRoutes:
    """The top plate of hexapod ``name`` from where it is (``measured``, world (7,)) to the pose
    ``goal`` (world (7,)), checked densely against every leg, joint-cone and rotation limit
    (3.7, 3.17).

    The straight route (linear position, SLERP orientation, minimum-jerk timing) comes first:
    it is the taught program's "move along the path from the initial to the final pose"
    (thesis 3.2). When it leaves the limits somewhere, the via-T0 routes of 3.23 are tried in
    their usual order. A plate already at ``goal`` (within :data:`AT_POSE`) gets no plan.

    Raises
    ------
    BadInput
        For an unknown hexapod, or when no route stays inside the limits (naming the limit and
        where the straight route leaves it).
    """
    found = [hb for hb in scene.hexapods if hb.name == name]
    if not found:
        raise BadInput(f"no hexapod {name!r}; the cell has {[h.name for h in scene.hexapods]}")
    hb = found[0]
    if _near(measured, goal):
        return HexapodRoutes("", name, {}, {}, {}, 0.0, BASE_TOLERANCE)
    T_from = hb.world2base @ transform_from_pose7(measured)
    T_to = hb.world2base @ transform_from_pose7(goal)
    d = float(np.linalg.norm(T_to[:3, 3] - T_from[:3, 3]))
    cos = (float(np.trace(T_from[:3, :3].T @ T_to[:3, :3])) - 1.0) / 2.0
    a = float(np.arccos(np.clip(cos, -1.0, 1.0)))
    duration = max(MIN_PLATE_SECONDS, PLATE_SECONDS_PER_STEP * max(d / 0.01, a / 0.1))
    direct = check_route(hb.geometry, [T_from, T_to], "direct", duration_per_segment=duration,
                         samples_per_segment=2 * MIN_SAMPLES_PER_SEGMENT)
    chosen = direct if direct.valid else plan_hexapod(
        name, hb.geometry, hb.base2world, T_from, T_to, neutral_top2base(hb.geometry),
        duration_per_segment=duration, samples_per_segment=MIN_SAMPLES_PER_SEGMENT).chosen
    if chosen is None:
        raise BadInput(f"{name}: no path from its top plate to the taught pose stays inside the "
                       f"limits (straight: {direct.violation}); teach a pose inside the limits")
    poses = np.array([pose7_from_transform(hb.base2world @ T) for T in chosen.top2base])
    dots = np.sum(poses[1:, 3:] * poses[:-1, 3:], axis=-1)
    flips = np.concatenate([[1.0], np.cumprod(np.where(dots < 0.0, -1.0, 1.0))])
    poses[:, 3:] *= flips[:, None]
    return HexapodRoutes("", name, {name: (chosen.times, poses)}, {name: chosen.name},
                         {name: chosen.worst_margin}, 0.0, BASE_TOLERANCE)
