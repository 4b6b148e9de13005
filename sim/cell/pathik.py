"""Inverse kinematics along a Cartesian path with null-space joint-limit avoidance.

A Cartesian controller of a redundant arm tracks the tool pose and uses the remaining degree of
freedom (the elbow swivel of the Panda) to stay away from its joint limits. At every knot,
warm-started from the previous one, a damped least-squares step on the pose error
``e = [p* - p ; log3(R* R^T)]`` (base-aligned, m and rad) plus the projection of the gradient
of ``w(q) = -sum ((q - q_mid) / (q_max - q_min))^2`` (Liegeois 1977) into the null space of the
Jacobian:

    dq = J^+ e + (I - J^+ J) k (q_mid - q) / (q_max - q_min)^2,   J^+ = J^T (J J^T + l^2 I)^-1

Without that term, plain warm-started IK drifts in the null space until a joint sits on its
limit and the solution jumps (observed on long transfers of the default cell).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from sim.robot.model import RobotModel

FloatArray = NDArray[np.float64]

#: Gain of the joint-limit-avoidance gradient in the null space.
NULL_GAIN = 0.3


class PathIKError(ValueError):
    """A knot of the path could not be reached (residuals in the message).

    Attributes
    ----------
    knot : int
        Index of the first knot not reached (into the targets of :func:`track_path`).
    """

    def __init__(self, message: str, knot: int) -> None:
        super().__init__(message)
        self.knot = int(knot)

    def __reduce__(self) -> tuple[type[PathIKError], tuple[str, int]]:
        return type(self), (str(self), self.knot)


def track_path(model: RobotModel, targets2base: FloatArray, q_seed: FloatArray, *,
               position_tolerance: float = 2e-5, orientation_tolerance: float = 2e-4,
               max_iterations: int = 150, min_iterations: int = 2) -> FloatArray:
    """Joint positions (K, 7) putting the tool frame on every target (K, 4, 4), base frame.

    Raises
    ------
    PathIKError
        When a knot does not converge (out of reach or beyond the limits).
    """
    m, d = model.model, model.data
    fid = model.frame_id(None)
    lo, hi = model.limits.lower, model.limits.upper
    mid, span2 = 0.5 * (lo + hi), (hi - lo) ** 2
    eye7, eye6 = np.eye(7), np.eye(6)
    q = np.clip(np.asarray(q_seed, dtype=np.float64), lo, hi)
    out = np.empty((len(targets2base), 7))
    for k, T in enumerate(targets2base):
        R_t, p_t = T[:3, :3], T[:3, 3]
        ok = False
        for it in range(max_iterations):
            pin.forwardKinematics(m, d, q)
            oMf = pin.updateFramePlacement(m, d, fid)
            e = np.concatenate([p_t - oMf.translation, pin.log3(R_t @ oMf.rotation.T)])
            ep, er = float(np.linalg.norm(e[:3])), float(np.linalg.norm(e[3:]))
            if ep < position_tolerance and er < orientation_tolerance and it >= min_iterations:
                ok = True
                break
            J = pin.computeFrameJacobian(m, d, q, fid, pin.LOCAL_WORLD_ALIGNED)
            Jp = J.T @ np.linalg.solve(J @ J.T + (1e-6 + float(e @ e)) * eye6, eye6)
            dq = Jp @ e + (eye7 - Jp @ J) @ (NULL_GAIN * (mid - q) / span2)
            step = float(np.max(np.abs(dq)))
            if step > 0.3:
                dq *= 0.3 / step
            q = np.clip(q + dq, lo, hi)
        if not ok:
            raise PathIKError(f"knot {k} of {len(targets2base)} not reached: residuals "
                              f"{ep:.3g} m, {er:.3g} rad after {max_iterations} iterations", k)
        out[k] = q
    return out
