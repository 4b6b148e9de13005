"""Closed-loop inverse kinematics (damped least squares) on a Pinocchio model; unchecked core.

Each iteration takes the frame's pose error in base-aligned axes,
``e = [p* - p ; log3(R* R^T)]`` (m, rad), and the frame Jacobian ``J`` (6 x 7,
``LOCAL_WORLD_ALIGNED``), and steps ``dq = J^T (J J^T + lambda^2 I)^-1 e`` with the
Levenberg-Marquardt damping ``lambda^2 = damping + |e|^2`` (large far away, small at the
solution, so it converges fast without blowing up near singularities). Joint limits: a joint
sitting on a bound whose step would push it further out is frozen (its Jacobian column zeroed) and
the step recomputed; every iterate is clipped into ``[lower, upper]``. Steps are capped at
``max_step`` rad per joint. :func:`solve_ik` never raises; the caller decides (``RobotModel``
raises :class:`~sim.robot.errors.IKError`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class IKResult:
    """Outcome of :func:`solve_ik`: best ``q`` (7,) in rad and its residuals (m, rad)."""

    q: FloatArray
    position_residual: float
    orientation_residual: float
    iterations: int
    converged: bool


def _error(model: pin.Model, data: pin.Data, frame_id: int, q: FloatArray,
           target_R: FloatArray, target_p: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Pose error (6,) and frame Jacobian (6, 7), both in base-aligned axes."""
    J = pin.computeFrameJacobian(model, data, q, frame_id, pin.LOCAL_WORLD_ALIGNED)
    oMf = pin.updateFramePlacement(model, data, frame_id)
    e = np.concatenate([target_p - oMf.translation, pin.log3(target_R @ oMf.rotation.T)])
    return e, J


def _step(J: FloatArray, e: FloatArray, lam2: float) -> FloatArray:
    return J.T @ np.linalg.solve(J @ J.T + lam2 * np.eye(6), e)


def solve_ik(model: pin.Model, data: pin.Data, frame_id: int, target2base: FloatArray,
             q_seed: FloatArray, lower: FloatArray, upper: FloatArray, *,
             position_tolerance: float, orientation_tolerance: float, max_iterations: int,
             damping: float = 1e-6, max_step: float = 0.3) -> IKResult:
    """Damped least-squares CLIK from ``q_seed`` (trusted input; see module docstring).

    Parameters
    ----------
    model, data : pinocchio Model and Data
    frame_id : int
        Pinocchio frame whose pose is to reach ``target2base``.
    target2base : ndarray, shape (4, 4)
        Target pose of the frame in the base frame.
    q_seed : ndarray, shape (7,)
        Start configuration, rad (clipped into the limits first).
    lower, upper : ndarray, shape (7,)
        Position limits, rad.
    position_tolerance, orientation_tolerance : float
        Convergence thresholds on ``|p* - p|`` (m) and the rotation angle (rad).
    max_iterations : int
    damping : float
        Constant part of ``lambda^2``.
    max_step : float
        Largest joint change per iteration, rad.

    Returns
    -------
    IKResult
        The last iterate if converged, else the iterate with the smallest weighted residual.
    """
    target_R, target_p = target2base[:3, :3], target2base[:3, 3]
    q = np.clip(q_seed, lower, upper)
    best: tuple[float, FloatArray, float, float] = (np.inf, q.copy(), np.inf, np.inf)
    for it in range(max_iterations + 1):
        e, J = _error(model, data, frame_id, q, target_R, target_p)
        ep, er = float(np.linalg.norm(e[:3])), float(np.linalg.norm(e[3:]))
        score = ep / position_tolerance + er / orientation_tolerance
        if score < best[0]:
            best = (score, q.copy(), ep, er)
        if ep <= position_tolerance and er <= orientation_tolerance:
            return IKResult(q=q, position_residual=ep, orientation_residual=er, iterations=it,
                            converged=True)
        if it == max_iterations:
            break
        lam2 = damping + float(e @ e)
        dq = _step(J, e, lam2)
        # Freeze joints on a bound that the step would push further out, then re-solve.
        blocked = ((q <= lower) & (dq < 0.0)) | ((q >= upper) & (dq > 0.0))
        if np.any(blocked):
            Jb = J.copy()
            Jb[:, blocked] = 0.0
            dq = _step(Jb, e, lam2)
            dq[blocked] = 0.0
        biggest = float(np.max(np.abs(dq)))
        if biggest > max_step:
            dq *= max_step / biggest
        q = np.clip(q + dq, lower, upper)
    return IKResult(q=best[1], position_residual=best[2], orientation_residual=best[3],
                    iterations=max_iterations, converged=False)
