"""Independent NumPy re-derivation of a layout: top plates (3.9), criterion (3.15), margins.

Nothing here touches CasADi; ``cell layout check`` and the solver's reported figures use it,
so a solution is always judged by the plain kinematics of :mod:`sim.hexapod.kinematics`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from sim.hexapod import check_pose, limit_margins
from skills.rotations import compact_axis_angle_from_matrix, transform_from_pose

from .problem import AXES, LayoutProblem

FloatArray = NDArray[np.float64]

#: Margin groups of every solution (m or rad; >= 0 when satisfied).
KINEMATIC_GROUPS = ("leg_min", "leg_max", "base_angle", "top_angle", "top_rotation")
BOUND_GROUPS = ("base_bounds", "workpiece_bounds", "theta_bounds")


def rot_z4(theta: float) -> FloatArray:
    """D(theta) of (3.8), shape (4, 4)."""
    c, s = np.cos(theta), np.sin(theta)
    D = np.eye(4)
    D[:2, :2] = [[c, -s], [s, c]]
    return D


def top2base_from_layout(base: FloatArray, workpiece: FloatArray, anchor: FloatArray,
                         theta: float, centering: FloatArray) -> FloatArray:
    """T_ij = B_i^-1 W_j A_ij D(theta_ij) C_i^-1 (3.9, 3.12).

    Parameters
    ----------
    base, workpiece, anchor, centering : ndarray, shape (6,)
        Euler poses p_b,i, p_w,j (world), A_ij (workpiece frame), C_i (top-plate frame).
    theta : float
        Rotation about the cone axis (rad).

    Returns
    -------
    top2base : ndarray, shape (4, 4)
    """
    B, W, A, C = (transform_from_pose(p) for p in (base, workpiece, anchor, centering))
    out: FloatArray = np.linalg.solve(B, W @ A @ rot_z4(theta) @ np.linalg.inv(C)).astype(
        np.float64)
    return out


def top_plates(problem: LayoutProblem, bases: FloatArray, workpieces: FloatArray,
               theta: FloatArray) -> FloatArray:
    """All top-plate poses T_ij in their base frames, shape (M, N, 4, 4)."""
    out = np.empty((problem.n_workpieces, problem.n_hexapods, 4, 4))
    for j, w in enumerate(problem.workpieces):
        for i, h in enumerate(problem.hexapods):
            out[j, i] = top2base_from_layout(bases[i], workpieces[j], w.anchors[i].pose,
                                             float(theta[j, i]), h.geometry.centering)
    return out


def _log_sq(R: FloatArray) -> float:
    return float(np.sum(compact_axis_angle_from_matrix(R) ** 2))


def criterion(problem: LayoutProblem, bases: FloatArray, workpieces: FloatArray,
              theta: FloatArray) -> float:
    """Criterion c of (3.15) with the exact rotation logarithm (A.16)."""
    lam_r, lam_o = problem.orientation_weight, problem.workpiece_weight
    T = top_plates(problem, bases, workpieces, theta)
    total = 0.0
    for j, w in enumerate(problem.workpieces):
        W = transform_from_pose(workpieces[j])
        W0 = transform_from_pose(w.desired_pose)
        total += lam_o * (float(np.sum((W[:3, 3] - W0[:3, 3]) ** 2))
                          + lam_r * _log_sq(W[:3, :3] @ W0[:3, :3].T))
        for i, h in enumerate(problem.hexapods):
            t0 = np.array([0.0, 0.0, h.geometry.neutral_height])
            total += float(np.sum((T[j, i, :3, 3] - t0) ** 2)) + lam_r * _log_sq(T[j, i, :3, :3])
    return total


def _bound_slack(x: FloatArray, bounds: FloatArray) -> float:
    lo, hi = bounds[0], bounds[1]
    free = (lo == hi)  # equal bounds lock a DoF: only their deviation counts
    slack = np.minimum(x - lo, hi - x)
    slack = np.where(free, 0.0 - np.abs(x - lo), slack) + 0.0
    finite = np.isfinite(slack)
    return float(np.min(slack[finite])) if np.any(finite) else float("inf")


def base_distances(bases: FloatArray) -> FloatArray:
    """Planar distances ||xy_i - xy_l|| of every base pair i < l (3.18), shape (N(N-1)/2,)."""
    n = bases.shape[0]
    return np.array([np.hypot(*(bases[i, :2] - bases[m, :2]))
                     for i in range(n) for m in range(i + 1, n)])


def layout_margins(problem: LayoutProblem, bases: FloatArray, workpieces: FloatArray,
                   theta: FloatArray) -> dict[str, float]:
    """Smallest slack of every constraint group over all pairs (m or rad; >= 0 satisfied).

    Groups: :data:`KINEMATIC_GROUPS` (3.7, 3.17), ``base_distance`` (3.18, when set) and
    :data:`BOUND_GROUPS` (3.19-3.21; a locked DoF counts as -|deviation|). Groups without a
    finite bound are left out.
    """
    T = top_plates(problem, bases, workpieces, theta)
    out = {g: float("inf") for g in KINEMATIC_GROUPS}
    for i, h in enumerate(problem.hexapods):
        m = limit_margins(h.geometry, T[:, i])
        for g in KINEMATIC_GROUPS:
            out[g] = min(out[g], float(np.min(m[g])))
    if problem.min_base_distance is not None and problem.n_hexapods > 1:
        out["base_distance"] = float(np.min(base_distances(bases)) - problem.min_base_distance)
    slacks = {
        "base_bounds": [_bound_slack(bases[i], h.base_bounds)
                        for i, h in enumerate(problem.hexapods)],
        "workpiece_bounds": [_bound_slack(workpieces[j], w.pose_bounds)
                             for j, w in enumerate(problem.workpieces)],
        "theta_bounds": [_bound_slack(theta[j, i:i + 1], np.array(
            [[0.0], [0.0]]) if not w.anchors[i].conical else np.array(w.theta_bounds)[:, None])
            for j, w in enumerate(problem.workpieces) for i in range(problem.n_hexapods)],
    }
    for g, values in slacks.items():
        v = min(values)
        if np.isfinite(v):
            out[g] = v
    return out


def max_violation(margins: dict[str, float]) -> float:
    """max(0, -min margin)."""
    return max(0.0, -min(margins.values())) if margins else 0.0


def violations(problem: LayoutProblem, bases: FloatArray, workpieces: FloatArray,
               theta: FloatArray, tol: float = 1e-7) -> list[dict[str, Any]]:
    """Every violated constraint, named: hexapod, workpiece, leg (1-based) and limit.

    Returns
    -------
    list of dict
        Entries ``{"hexapod", "workpiece", "leg", "limit", "value", "bound", "excess"}``
        (``leg`` is None for plate-level limits, ``workpiece`` None for base-level ones),
        sorted by decreasing excess (m or rad).
    """
    T = top_plates(problem, bases, workpieces, theta)
    out: list[dict[str, Any]] = []
    for j, w in enumerate(problem.workpieces):
        for i, h in enumerate(problem.hexapods):
            for v in check_pose(h.geometry, T[j, i], tol=tol):
                out.append({"hexapod": h.name, "workpiece": w.name,
                            "leg": None if v.leg is None else v.leg + 1, "limit": v.limit,
                            "value": v.value, "bound": v.bound, "excess": v.excess})
    if problem.min_base_distance is not None:
        n = problem.n_hexapods
        for i in range(n):
            for m in range(i + 1, n):
                dist = float(np.hypot(*(bases[i, :2] - bases[m, :2])))
                if dist < problem.min_base_distance - tol:
                    out.append({"hexapod": f"{problem.hexapods[i].name}-"
                                f"{problem.hexapods[m].name}", "workpiece": None, "leg": None,
                                "limit": "base_distance", "value": dist,
                                "bound": problem.min_base_distance,
                                "excess": problem.min_base_distance - dist})
    for i, h in enumerate(problem.hexapods):
        for k, axis in enumerate(AXES):
            lo, hi = h.base_bounds[:, k]
            x = bases[i, k]
            if x < lo - tol or x > hi + tol:
                out.append({"hexapod": h.name, "workpiece": None, "leg": None,
                            "limit": f"base_bounds.{axis}", "value": float(x),
                            "bound": float(lo if x < lo else hi),
                            "excess": float(max(lo - x, x - hi))})
    out.sort(key=lambda e: -e["excess"])
    return out
