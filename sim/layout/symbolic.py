"""CasADi expressions of the kinematic chain (3.9), the criterion (3.15) and constraints (3.17).

One :class:`casadi.Function` per hexapod geometry maps the variables of one hexapod-workpiece
pair (p_b,i, p_w,j, theta_ij) and the anchor pose A_ij to the pair's criterion term and its
19 constraint rows; the full programme calls it once per pair (build once, reuse).

Smooth forms (all exact reformulations of (3.7) and (3.17)):

* leg length: d_min^2 <= ||l_k||^2 <= d_max^2;
* joint cones: cos phi_max <= (e . l_k) / ||l_k|| <= cos phi_min with e = e_z (base) or
  R e_z (top) -- no arccos, whose derivative is unbounded at 1;
* top-plate rotation: tr R >= 1 + 2 cos xi_max, equivalent to ||log R|| <= xi_max.

The rotation terms ||log R||^2 = theta^2 of (3.15) are exact: theta^2 = arccos(1 - u)^2 with
u = 1 - cos theta (computed as sin^2 theta / (1 + cos theta) from the skew part of R while
cos theta > 0, to avoid cancellation at small angles), evaluated by its Taylor series
2u + u^2/3 + 4u^3/45 for u < 1e-4, where the arccos form has a 0/0 derivative (the two
branches are selected without NaN leaking into the derivative).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from sim.hexapod import HexapodGeometry
from skills.rotations import transform_from_pose

FloatArray = NDArray[np.float64]

#: Rows of one hexapod-workpiece pair, in order: 6 squared leg lengths, 6 base cone cosines,
#: 6 top cone cosines, 1 trace of R.
PAIR_ROWS = 19
_SERIES_BELOW = 1e-4


def rot_x(a: ca.SX) -> ca.SX:
    """Elemental rotation about x."""
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, c, -s), ca.horzcat(0, s, c))


def rot_y(b: ca.SX) -> ca.SX:
    """Elemental rotation about y."""
    c, s = ca.cos(b), ca.sin(b)
    return ca.vertcat(ca.horzcat(c, 0, s), ca.horzcat(0, 1, 0), ca.horzcat(-s, 0, c))


def rot_z(g: ca.SX) -> ca.SX:
    """Elemental rotation about z (also R(theta) of (3.8))."""
    c, s = ca.cos(g), ca.sin(g)
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


def rotation_from_euler(p: ca.SX) -> ca.SX:
    """R = Rx(a) Ry(b) Rz(g) of pose p = [x, y, z, a, b, g] (A.4)."""
    return rot_x(p[3]) @ rot_y(p[4]) @ rot_z(p[5])


def rotation_angle_squared(R: ca.SX) -> ca.SX:
    """||log R||^2 (A.16), exact and twice differentiable everywhere except theta = pi."""
    cos = (ca.trace(R) - 1.0) / 2.0
    vee = ca.vertcat(R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1])
    sin2 = ca.sumsqr(vee) / 4.0
    # u = 1 - cos(theta); sin^2/(1 + cos) has no cancellation at small theta, 1 - cos none
    # near pi; the two agree (with their derivatives) where they are switched at cos = 0
    u = ca.if_else(cos > 0.0, sin2 / (1.0 + ca.fmax(cos, 0.0)), 1.0 - cos)
    series = 2.0 * u + u**2 / 3.0 + 4.0 * u**3 / 45.0
    u_safe = ca.if_else(u < _SERIES_BELOW, _SERIES_BELOW, ca.fmin(u, 2.0))
    exact = ca.acos(1.0 - u_safe) ** 2
    return ca.if_else(u < _SERIES_BELOW, series, exact)


@dataclass(frozen=True)
class PairFunction:
    """The compiled pair function of one geometry and its row bounds.

    Attributes
    ----------
    function : casadi.Function
        ``(pb[6], pw[6], theta[1], anchor[6]) -> (cost, rows[19], top2base[4, 4])``.
    lower, upper : ndarray, shape (19,)
        Bounds of the rows (+-inf where a side cannot be active).
    scale : ndarray, shape (19,)
        Factor converting each row's residual to metres or radians (first order), used by the
        elastic re-solve.
    """

    function: ca.Function
    lower: FloatArray
    upper: FloatArray
    scale: FloatArray


def build_pair_function(geom: HexapodGeometry, orientation_weight: float) -> PairFunction:
    """Pair criterion term ||t_ij - t0||^2 + lambda_r ||log R_ij||^2 (3.15) and rows (3.17).

    T_ij = B_i^-1 W_j A_ij D(theta_ij) C_i^-1 (3.9), with B_i, W_j, A_ij from XYZ Euler poses.
    """
    pb, pw, anchor = ca.SX.sym("pb", 6), ca.SX.sym("pw", 6), ca.SX.sym("anchor", 6)
    theta = ca.SX.sym("theta")
    Rb, tb = rotation_from_euler(pb), pb[:3]
    Rw, tw = rotation_from_euler(pw), pw[:3]
    Ra, ta = rotation_from_euler(anchor), anchor[:3]
    C = transform_from_pose(geom.centering)
    Cinv_R = ca.DM(C[:3, :3].T)
    Cinv_t = ca.DM(-C[:3, :3].T @ C[:3, 3])
    # world frame of the centring element, then the top plate, then into the base frame
    Rc = Rw @ Ra @ rot_z(theta)
    tc = Rw @ ta + tw
    Rt_world = Rc @ Cinv_R
    tt_world = Rc @ Cinv_t + tc
    R = Rb.T @ Rt_world
    t = Rb.T @ (tt_world - tb)
    top2base = ca.vertcat(ca.horzcat(R, t), ca.DM([[0, 0, 0, 1]]))
    t0 = ca.DM([0.0, 0.0, geom.neutral_height])
    cost = ca.sumsqr(t - t0) + orientation_weight * rotation_angle_squared(R)
    vb, vt = ca.DM(geom.base_joints), ca.DM(geom.top_joints)
    sq, cb, ct = [], [], []
    for k in range(6):
        leg = t + R @ vt[k, :].T - vb[k, :].T  # (3.1)
        d2 = ca.sumsqr(leg)
        d = ca.sqrt(d2)
        sq.append(d2)
        cb.append(leg[2] / d)
        ct.append(ca.dot(leg, R[:, 2]) / d)
    rows = ca.vertcat(*sq, *cb, *ct, ca.trace(R))
    f = ca.Function("pair", [pb, pw, theta, anchor], [cost, rows, top2base],
                    ["pb", "pw", "theta", "anchor"], ["cost", "rows", "top2base"])
    (dlo, dhi), (blo, bhi), (tlo, thi) = geom.leg_length, geom.base_joint_angle, \
        geom.top_joint_angle
    inf = np.inf
    lower = np.concatenate([np.full(6, dlo**2), np.full(6, np.cos(bhi)), np.full(6, np.cos(thi)),
                            [1.0 + 2.0 * np.cos(geom.max_top_rotation)]])
    upper = np.concatenate([np.full(6, dhi**2), np.full(6, np.cos(blo) if blo > 0 else inf),
                            np.full(6, np.cos(tlo) if tlo > 0 else inf), [inf]])
    # d(d^2)/dd = 2d; d(cos phi)/dphi = -sin phi; d(tr R)/dxi = -2 sin xi
    scale = np.concatenate([np.full(6, 1.0 / (2.0 * dhi)),
                            np.full(6, 1.0 / max(np.sin(bhi), 1e-3)),
                            np.full(6, 1.0 / max(np.sin(thi), 1e-3)),
                            [1.0 / max(2.0 * np.sin(geom.max_top_rotation), 1e-3)]])
    return PairFunction(f, lower, upper, scale)


def build_workpiece_function(orientation_weight: float) -> ca.Function:
    """Workpiece criterion term ||t_w - t0,j||^2 + lambda_r ||log R_w R0,j^T||^2 of (3.15).

    ``(pw[6], desired[6]) -> cost``; the caller multiplies by lambda_o.
    """
    pw, p0 = ca.SX.sym("pw", 6), ca.SX.sym("desired", 6)
    R = rotation_from_euler(pw) @ rotation_from_euler(p0).T
    cost = ca.sumsqr(pw[:3] - p0[:3]) + orientation_weight * rotation_angle_squared(R)
    return ca.Function("workpiece", [pw, p0], [cost], ["pw", "desired"], ["cost"])
