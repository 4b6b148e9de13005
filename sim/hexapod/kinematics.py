"""Inverse kinematics and workspace limits of a passive hexapod (thesis 3.1.1, (3.1)-(3.7)).

Every function accepts one top-plate pose ``top2base`` of shape (4, 4) or a batch of shape
(N, 4, 4) (for dense checks along a path); results gain the leading axis N accordingly.

Joint angles use the physical definitions: phi_b,k is the angle between leg k and the base
z axis and phi_t,k the angle between leg k and the top plate's z axis (3.5). The thesis's (3.3),
phi_b = pi/2 - rho with rho the azimuth of (A.2), is not that angle (rho is measured in the
x-y plane), so it is not used.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import GeometryError
from .geometry import HexapodGeometry

FloatArray = NDArray[np.float64]

#: Keys of :func:`limit_margins`, in a fixed order.
MARGIN_KINDS = ("leg_min", "leg_max", "base_angle", "top_angle", "top_rotation")
#: Limit names a :class:`Violation` can carry.
LIMIT_NAMES = ("leg_min", "leg_max", "base_angle_min", "base_angle_max", "top_angle_min",
               "top_angle_max", "top_rotation")


def _poses(top2base: ArrayLike) -> FloatArray:
    T = np.asarray(top2base, dtype=np.float64)
    if T.ndim not in (2, 3) or T.shape[-2:] != (4, 4):
        raise GeometryError(
            f"Expected top2base with shape (4, 4) or (N, 4, 4), got shape {T.shape}")
    if not np.all(np.isfinite(T)):
        raise GeometryError("Expected finite values in top2base, got NaN or inf")
    return T


def _leg_vectors(geom: HexapodGeometry, T: FloatArray) -> FloatArray:
    R = T[..., :3, :3]
    t = T[..., :3, 3]
    # (3.1): l_b,k = t + R v_t,k - v_b,k
    return t[..., None, :] + np.einsum("...ij,kj->...ki", R, geom.top_joints) - geom.base_joints


def leg_vectors(geom: HexapodGeometry, top2base: ArrayLike) -> FloatArray:
    """Leg vectors from base joint to top joint in the base frame (3.1).

    Parameters
    ----------
    geom : HexapodGeometry
        The hexapod.
    top2base : array-like, shape (4, 4) or (N, 4, 4)
        Pose T of the top plate in the base frame (m).

    Returns
    -------
    legs : ndarray, shape (6, 3) or (N, 6, 3)
        l_b,k = t + R v_t,k - v_b,k, base frame (m).
    """
    return _leg_vectors(geom, _poses(top2base))


def leg_lengths(geom: HexapodGeometry, top2base: ArrayLike) -> FloatArray:
    """Leg lengths d_k = ||l_b,k|| (3.2).

    Returns
    -------
    lengths : ndarray, shape (6,) or (N, 6)
        Joint-centre distance of each leg (m).
    """
    return np.linalg.norm(leg_vectors(geom, top2base), axis=-1)


def _angle_between(u: FloatArray, v: FloatArray) -> FloatArray:
    """Angle between vectors along the last axis, accurate near 0 and pi (atan2 form)."""
    cross = np.linalg.norm(np.cross(u, v), axis=-1)
    dot = np.sum(u * v, axis=-1)
    return np.arctan2(cross, dot)


def _joint_angles(geom: HexapodGeometry, T: FloatArray, legs: FloatArray
                  ) -> tuple[FloatArray, FloatArray]:
    ez = np.array([0.0, 0.0, 1.0])
    phi_b = _angle_between(legs, np.broadcast_to(ez, legs.shape))
    top_z = np.broadcast_to(T[..., None, :3, 2], legs.shape)
    phi_t = _angle_between(legs, top_z)
    return phi_b, phi_t


def joint_angles(geom: HexapodGeometry, top2base: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Angles of each leg to the base and top-plate z axes (physical form of (3.3), (3.5)).

    Returns
    -------
    phi_b : ndarray, shape (6,) or (N, 6)
        Angle between leg k and the base z axis (rad), in [0, pi].
    phi_t : ndarray, shape (6,) or (N, 6)
        Angle between leg k and the top plate's z axis R e_z (rad), in [0, pi].
    """
    T = _poses(top2base)
    return _joint_angles(geom, T, _leg_vectors(geom, T))


def top_rotation_angle(top2base: ArrayLike) -> FloatArray:
    """Rotation of the top plate relative to the neutral orientation, ||log R|| (A.16).

    The neutral pose T0 (3.14) has R0 = I, so this is the rotation angle of R itself,
    computed as atan2(||vee(R - R^T)|| / 2, (tr R - 1) / 2), accurate near 0 and pi.

    Returns
    -------
    angle : ndarray, shape () or (N,)
        Angle in [0, pi] (rad).
    """
    R = _poses(top2base)[..., :3, :3]
    vee = np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0],
                    R[..., 1, 0] - R[..., 0, 1]], axis=-1)
    cos = (np.trace(R, axis1=-2, axis2=-1) - 1.0) / 2.0
    return np.arctan2(np.linalg.norm(vee, axis=-1) / 2.0, cos)


def _all_slacks(geom: HexapodGeometry, top2base: ArrayLike) -> dict[str, FloatArray]:
    """Slack of every limit of every leg, >= 0 when satisfied (m or rad)."""
    T = _poses(top2base)
    legs = _leg_vectors(geom, T)
    d = np.linalg.norm(legs, axis=-1)
    phi_b, phi_t = _joint_angles(geom, T, legs)
    (dlo, dhi), (blo, bhi), (tlo, thi) = geom.leg_length, geom.base_joint_angle, \
        geom.top_joint_angle
    # A lower angle bound <= 0 cannot be violated (angles are >= 0): it is left out (+inf).
    inf = np.full_like(phi_b, np.inf)
    return {
        "leg_min": d - dlo, "leg_max": dhi - d,
        "base_angle_min": phi_b - blo if blo > 0.0 else inf, "base_angle_max": bhi - phi_b,
        "top_angle_min": phi_t - tlo if tlo > 0.0 else inf, "top_angle_max": thi - phi_t,
        "top_rotation": geom.max_top_rotation - top_rotation_angle(T),
    }


def limit_margins(geom: HexapodGeometry, top2base: ArrayLike) -> dict[str, FloatArray]:
    """Smallest slack of each limit kind over the six legs, (3.7) and (3.17).

    Parameters
    ----------
    geom : HexapodGeometry
        The hexapod.
    top2base : array-like, shape (4, 4) or (N, 4, 4)
        Top-plate pose(s) in the base frame.

    Returns
    -------
    margins : dict of str to ndarray, each of shape () or (N,)
        Keys :data:`MARGIN_KINDS`: ``leg_min`` = min_k d_k - d_min and ``leg_max`` =
        d_max - max_k d_k (m); ``base_angle`` and ``top_angle`` = smallest distance of any
        phi_b,k / phi_t,k to the nearer end of its interval (rad, negative outside; a lower
        bound of 0 cannot be violated and is left out, so this is then phi_max - max_k phi);
        ``top_rotation`` = xi_max - ||log R|| (rad). Each is >= 0 exactly when satisfied.
    """
    s = _all_slacks(geom, top2base)
    return {
        "leg_min": s["leg_min"].min(axis=-1),
        "leg_max": s["leg_max"].min(axis=-1),
        "base_angle": np.minimum(s["base_angle_min"], s["base_angle_max"]).min(axis=-1),
        "top_angle": np.minimum(s["top_angle_min"], s["top_angle_max"]).min(axis=-1),
        "top_rotation": s["top_rotation"],
    }


@dataclass(frozen=True)
class Violation:
    """One violated limit of one leg (or of the top plate).

    Attributes
    ----------
    limit : str
        One of :data:`LIMIT_NAMES`.
    leg : int or None
        Leg index k, 0-based (``None`` for ``top_rotation``). Messages print it 1-based as in
        the thesis (k = 1..6).
    value : float
        The offending leg length (m) or angle (rad).
    bound : float
        The limit it crosses.
    excess : float
        How far beyond the limit (> 0, m or rad).
    sample : int or None
        Index in the batch of poses, ``None`` for a single pose.
    """

    limit: str
    leg: int | None
    value: float
    bound: float
    excess: float
    sample: int | None = None

    def describe(self) -> str:
        """One line, e.g. ``leg 3 leg_max: 0.3312 > 0.32 (by 0.0112)``."""
        who = "top plate" if self.leg is None else f"leg {self.leg + 1}"
        rel = "<" if self.limit.endswith("_min") else ">"
        at = "" if self.sample is None else f" at sample {self.sample}"
        return (f"{who} {self.limit}: {self.value:.6g} {rel} {self.bound:.6g} "
                f"(by {self.excess:.3g}){at}")


def check_pose(geom: HexapodGeometry, top2base: ArrayLike, tol: float = 0.0
               ) -> list[Violation]:
    """Every violated limit of a top-plate pose or of a batch of poses.

    Parameters
    ----------
    geom : HexapodGeometry
        The hexapod.
    top2base : array-like, shape (4, 4) or (N, 4, 4)
        Top-plate pose(s) in the base frame.
    tol : float, optional
        Violations up to ``tol`` (m or rad) are accepted.

    Returns
    -------
    violations : list of Violation
        Empty when the pose is inside the workspace; ordered by sample, then limit, then leg.
    """
    T = _poses(top2base)
    single = T.ndim == 2
    Tb = T[None] if single else T
    s = _all_slacks(geom, Tb)
    legs = _leg_vectors(geom, Tb)
    d = np.linalg.norm(legs, axis=-1)
    phi_b, phi_t = _joint_angles(geom, Tb, legs)
    rot = top_rotation_angle(Tb)
    values = {"leg_min": d, "leg_max": d, "base_angle_min": phi_b, "base_angle_max": phi_b,
              "top_angle_min": phi_t, "top_angle_max": phi_t}
    bounds = {"leg_min": geom.leg_length[0], "leg_max": geom.leg_length[1],
              "base_angle_min": geom.base_joint_angle[0],
              "base_angle_max": geom.base_joint_angle[1],
              "top_angle_min": geom.top_joint_angle[0], "top_angle_max": geom.top_joint_angle[1]}
    out: list[Violation] = []
    for n in range(Tb.shape[0]):
        sample = None if single else n
        for name in LIMIT_NAMES:
            if name == "top_rotation":
                if s[name][n] < -tol:
                    out.append(Violation(name, None, float(rot[n]), geom.max_top_rotation,
                                         float(-s[name][n]), sample))
                continue
            for k in np.flatnonzero(s[name][n] < -tol):
                out.append(Violation(name, int(k), float(values[name][n, k]), bounds[name],
                                     float(-s[name][n, k]), sample))
    return out
