"""Rotations in three dimensions: Euler XYZ angles, matrices, quaternions, rotation log (A.1).

Conventions (project-wide): quaternions are ``[w, x, y, z]``; Euler poses are
``[x, y, z, a, b, g]`` with ``R = Rx(a) Ry(b) Rz(g)`` (A.4); a rotation matrix ``R`` maps
body-frame coordinates to the reference frame. Every function is vectorised over leading axes.
Quaternion algebra and SLERP live in :mod:`skills.quaternions` and are re-exported here, so
``from skills.rotations import slerp`` works.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import RotationError, ShapeError
from .quaternions import (
    QUATERNION_TOLERANCE,
    _as_float,
    check_last_axis,
    check_quaternion,
    compact_axis_angle_from_quaternion,
    make_quaternions_continuous,
    pick_closest_quaternion,
    quaternion_conjugate,
    quaternion_distance,
    quaternion_from_compact_axis_angle,
    quaternion_multiply,
    random_quaternion,
    slerp,
    slerp_angular_velocity,
)
from .validation import check_finite

__all__ = [
    "MATRIX_TOLERANCE",
    "QUATERNION_TOLERANCE",
    "check_matrix",
    "check_quaternion",
    "compact_axis_angle_from_matrix",
    "compact_axis_angle_from_quaternion",
    "euler_xyz_from_matrix",
    "make_quaternions_continuous",
    "matrix_from_compact_axis_angle",
    "matrix_from_euler_xyz",
    "matrix_from_quaternion",
    "pick_closest_quaternion",
    "pose_from_transform",
    "quaternion_conjugate",
    "quaternion_distance",
    "quaternion_from_compact_axis_angle",
    "quaternion_from_matrix",
    "quaternion_multiply",
    "random_matrix",
    "random_quaternion",
    "rotation_distance",
    "slerp",
    "slerp_angular_velocity",
    "transform_from_pose",
]

FloatArray = NDArray[np.float64]

MATRIX_TOLERANCE = 1e-6
"""Largest accepted entry of ``|R^T R - I|`` for a rotation matrix (R is not re-projected)."""

GIMBAL_TOLERANCE = 1e-15
"""``cos(beta)`` below which :func:`euler_xyz_from_matrix` uses the gimbal-lock rule (A.9-A.11).

The regular branch stays accurate arbitrarily close to gimbal lock (gamma is computed from the
alpha actually chosen), so the rule only needs to catch ``r13 = +-1`` up to rounding."""


def check_matrix(R: ArrayLike, name: str = "R", tol: float = MATRIX_TOLERANCE) -> FloatArray:
    """Validate rotation matrix (matrices) and return them as float64.

    Parameters
    ----------
    R : array-like, shape (..., 3, 3)
        Rotation matrices.
    name : str, optional
        Name used in error messages.
    tol : float, optional
        Largest accepted entry of ``|R^T R - I|``; the determinant must be positive.

    Raises
    ------
    ShapeError
        Wrong shape. NonFiniteError: NaN or inf. RotationError: not orthonormal or a reflection.
    """
    arr = _as_float(R, name)
    if arr.ndim < 2 or arr.shape[-2:] != (3, 3):
        raise ShapeError(f"Expected {name} with shape (..., 3, 3) (rotation matrix), got an array "
                         f"of shape {arr.shape}")
    check_finite(arr, name)
    err = np.abs(np.swapaxes(arr, -1, -2) @ arr - np.eye(3)).max(axis=(-2, -1))
    det = np.linalg.det(arr)
    bad = (err > tol) | (det <= 0.0)
    if np.any(bad):
        where = tuple(int(i) for i in np.argwhere(bad)[0])
        at = f" at index {where}" if where else ""
        raise RotationError(
            f"Expected a rotation matrix {name} (|R^T R - I| <= {tol:g}, det(R) = +1), got "
            f"|R^T R - I| = {float(err[where]):.3g} and det(R) = {float(det[where]):.6g}{at}; "
            f"re-orthonormalise it (e.g. through quaternion_from_matrix)")
    return arr


def _matrix_from_euler(e: FloatArray) -> FloatArray:
    sa, sb, sg = np.moveaxis(np.sin(e), -1, 0)
    ca, cb, cg = np.moveaxis(np.cos(e), -1, 0)
    rows = [[cb * cg, -cb * sg, sb],
            [ca * sg + cg * sa * sb, ca * cg - sa * sb * sg, -cb * sa],
            [sa * sg - ca * cg * sb, cg * sa + ca * sb * sg, ca * cb]]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def matrix_from_euler_xyz(e: ArrayLike) -> FloatArray:
    """Rotation matrix ``R = Rx(a) Ry(b) Rz(g)`` of XYZ Euler angles (A.4).

    Parameters
    ----------
    e : array-like, shape (..., 3)
        Angles ``[a, b, g]`` [rad].

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    return _matrix_from_euler(check_last_axis(e, "e", 3, "Euler angles [a, b, g]"))


def _euler_from_matrix(R: FloatArray) -> FloatArray:
    r13 = R[..., 0, 2]
    r21, r22, r23 = R[..., 1, 0], R[..., 1, 1], R[..., 1, 2]
    r31, r32, r33 = R[..., 2, 0], R[..., 2, 1], R[..., 2, 2]
    cb = np.hypot(r23, r33)
    beta = np.arctan2(r13, cb)                           # (A.6) = arcsin(r13), better conditioned
    gimbal = cb < GIMBAL_TOLERANCE
    # (A.10), checked: with b = +-pi/2 and g = 0, r21 = sin(b) sin(a) and r22 = cos(a), so
    # sign(b) atan2(r21, r22) = a reproduces R for both signs; the thesis formula is right
    # (written there with atan, which loses the quadrant).
    alpha = np.where(gimbal, np.sign(beta) * np.arctan2(r21, r22), np.arctan2(-r23, r33))  # A.7
    # (A.8) as the row [sin g, cos g, 0] of Rx(a)^T R = Ry(b) Rz(g): equal to atan2(-r12, r11)
    # for exact input, but consistent with the alpha actually chosen, so near gimbal lock the
    # error in alpha is absorbed by gamma and the angles still reproduce R to rounding.
    ca, sa = np.cos(alpha), np.sin(alpha)
    gamma = np.where(gimbal, 0.0, np.arctan2(ca * r21 + sa * r31, ca * r22 + sa * r32))  # A.11
    return np.stack([alpha, beta, gamma], axis=-1)


def euler_xyz_from_matrix(R: ArrayLike) -> FloatArray:
    """XYZ Euler angles of rotation matrix (matrices), inverse of :func:`matrix_from_euler_xyz`.

    Implements (A.6-A.8) with ``atan2``; at gimbal lock (``r13 = +-1``) ``g = 0`` and
    ``a = sign(b) atan2(r21, r22)`` (A.9-A.11).

    Parameters
    ----------
    R : array-like, shape (..., 3, 3)
        Rotation matrices.

    Returns
    -------
    ndarray, shape (..., 3)
        ``[a, b, g]`` with ``a, g`` in ``[-pi, pi]`` and ``b`` in ``[-pi/2, pi/2]``.
    """
    return _euler_from_matrix(check_matrix(R))


def _quaternion_from_matrix(R: FloatArray) -> FloatArray:
    r = R
    tr = r[..., 0, 0] + r[..., 1, 1] + r[..., 2, 2]
    d21, d02, d10 = r[..., 2, 1] - r[..., 1, 2], r[..., 0, 2] - r[..., 2, 0], \
        r[..., 1, 0] - r[..., 0, 1]
    s01, s02, s12 = r[..., 0, 1] + r[..., 1, 0], r[..., 0, 2] + r[..., 2, 0], \
        r[..., 1, 2] + r[..., 2, 1]
    # Row k is 4 q_k q for the case that q_k is the largest component (A.14-A.15 for k = 0).
    cand = np.stack([
        np.stack([1.0 + tr, d21, d02, d10], axis=-1),
        np.stack([d21, 1.0 + r[..., 0, 0] - r[..., 1, 1] - r[..., 2, 2], s01, s02], axis=-1),
        np.stack([d02, s01, 1.0 - r[..., 0, 0] + r[..., 1, 1] - r[..., 2, 2], s12], axis=-1),
        np.stack([d10, s02, s12, 1.0 - r[..., 0, 0] - r[..., 1, 1] + r[..., 2, 2]], axis=-1),
    ], axis=-2)
    # Shepperd: the largest of trace, r11, r22, r33 picks the best-conditioned row.
    k = np.argmax(np.stack([tr, r[..., 0, 0], r[..., 1, 1], r[..., 2, 2]], axis=-1), axis=-1)
    q = np.take_along_axis(cand, k[..., None, None], axis=-2)[..., 0, :]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0.0, -q, q)


def quaternion_from_matrix(R: ArrayLike) -> FloatArray:
    """Unit quaternion of rotation matrix (matrices) by Shepperd's method (A.13-A.15).

    Parameters
    ----------
    R : array-like, shape (..., 3, 3)
        Rotation matrices.

    Returns
    -------
    ndarray, shape (..., 4)
        ``[w, x, y, z]`` with ``w >= 0`` (canonical sign). Accurate also at 180 degrees,
        where (A.14-A.15) divide by ``v = 0``.
    """
    return _quaternion_from_matrix(check_matrix(R))


def _matrix_from_quaternion(q: FloatArray) -> FloatArray:
    w, x, y, z = np.moveaxis(q, -1, 0)
    rows = [[1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)],
            [2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)],
            [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)]]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def matrix_from_quaternion(q: ArrayLike) -> FloatArray:
    """Rotation matrix of unit quaternion(s) ``[w, x, y, z]``.

    Parameters
    ----------
    q : array-like, shape (..., 4)

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    return _matrix_from_quaternion(check_quaternion(q))


def _skew_part(R: FloatArray) -> FloatArray:
    """``[r32 - r23, r13 - r31, r21 - r12] = 2 sin(theta) n`` (A.16)."""
    return np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0],
                     R[..., 1, 0] - R[..., 0, 1]], axis=-1)


def _angle_of(R: FloatArray, v: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Rotation angle in [0, pi] and its cosine; atan2 is accurate near 0 and pi, arccos is not."""
    cos_t = 0.5 * (R[..., 0, 0] + R[..., 1, 1] + R[..., 2, 2] - 1.0)
    return np.arctan2(0.5 * np.linalg.norm(v, axis=-1), cos_t), cos_t


def _compact_from_matrix(R: FloatArray) -> FloatArray:
    v = _skew_part(R)
    theta, cos_t = _angle_of(R, v)
    with np.errstate(divide="ignore", invalid="ignore"):
        # theta / (2 sin theta) v; sinc keeps theta -> 0 exact (log(I) = 0, A.16).
        a_regular = v / (2.0 * np.sinc(theta / np.pi))[..., None]
        # Near theta = pi the skew part vanishes. The symmetric part gives the axis:
        # (R + R^T)/2 - cos(theta) I = (1 - cos(theta)) n n^T, which at theta = pi is R + I.
        # Its column with the largest diagonal entry j is best conditioned; normalised it
        # has n_j > 0. The sign of n is then taken from the skew part (n . v >= 0); at exactly
        # theta = pi, where v = 0 and both signs are the same rotation, n_j > 0 is kept.
        B = 0.5 * (R + np.swapaxes(R, -1, -2)) - cos_t[..., None, None] * np.eye(3)
        j = np.argmax(np.diagonal(B, axis1=-2, axis2=-1), axis=-1)
        col = np.take_along_axis(B, j[..., None, None], axis=-1)[..., 0]
        n = col / np.linalg.norm(col, axis=-1, keepdims=True)
        n = np.where((np.sum(n * v, axis=-1) < 0.0)[..., None], -n, n)
        a_pi = theta[..., None] * n
    return np.where((cos_t < 0.0)[..., None], a_pi, a_regular)


def compact_axis_angle_from_matrix(R: ArrayLike) -> FloatArray:
    """Rotation logarithm ``log(R) = theta n`` (A.16), including ``theta = pi`` and ``theta -> 0``.

    Parameters
    ----------
    R : array-like, shape (..., 3, 3)
        Rotation matrices.

    Returns
    -------
    ndarray, shape (..., 3)
        Exponential coordinates with ``|log(R)| = theta`` in ``[0, pi]``. Near ``theta = pi``
        the axis comes from the symmetric part (column of ``R + I`` with the largest diagonal
        entry) and its sign from the skew part; at exactly ``theta = pi`` (no skew part) the
        axis component of largest magnitude is made positive (ties broken by rounding).
    """
    return _compact_from_matrix(check_matrix(R))


def _matrix_from_compact(a: FloatArray) -> FloatArray:
    theta = np.linalg.norm(a, axis=-1)
    s1 = np.sinc(theta / np.pi)                             # sin(theta) / theta
    s2 = 0.5 * np.sinc(theta / (2.0 * np.pi)) ** 2          # (1 - cos(theta)) / theta^2
    x, y, z = np.moveaxis(a, -1, 0)
    zero = np.zeros_like(x)
    K = np.stack([np.stack([zero, -z, y], -1), np.stack([z, zero, -x], -1),
                  np.stack([-y, x, zero], -1)], axis=-2)
    return (np.cos(theta)[..., None, None] * np.eye(3) + s1[..., None, None] * K
            + s2[..., None, None] * (a[..., :, None] * a[..., None, :]))


def matrix_from_compact_axis_angle(a: ArrayLike) -> FloatArray:
    """Rotation matrix ``exp([a]x)`` of rotation vector(s) (Rodrigues' formula).

    Parameters
    ----------
    a : array-like, shape (..., 3)
        Rotation vectors ``theta n`` [rad]; exact also for ``theta -> 0``.

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    return _matrix_from_compact(check_last_axis(a, "a", 3, "a rotation vector theta*n"))


def rotation_distance(R1: ArrayLike, R2: ArrayLike) -> FloatArray:
    """Geodesic distance ``d(R1, R2) = |log(R2 R1^T)|`` on SO(3) [rad] (A.16).

    Parameters
    ----------
    R1, R2 : array-like, shape (..., 3, 3)
        Rotation matrices; leading axes broadcast.

    Returns
    -------
    ndarray, shape (...)
        Angle in ``[0, pi]``; symmetric in its arguments.
    """
    M = check_matrix(R2, "R2") @ np.swapaxes(check_matrix(R1, "R1"), -1, -2)
    return _angle_of(M, _skew_part(M))[0]


def transform_from_pose(p: ArrayLike) -> FloatArray:
    """Homogeneous transform of Euler pose(s) ``[x, y, z, a, b, g]`` (A.4, ``f^Eul``).

    Parameters
    ----------
    p : array-like, shape (..., 6)
        Position [m] and XYZ Euler angles [rad].

    Returns
    -------
    ndarray, shape (..., 4, 4)
    """
    arr = check_last_axis(p, "p", 6, "a pose [x, y, z, a, b, g]")
    T = np.zeros(arr.shape[:-1] + (4, 4))
    T[..., :3, :3] = _matrix_from_euler(arr[..., 3:])
    T[..., :3, 3] = arr[..., :3]
    T[..., 3, 3] = 1.0
    return T


def pose_from_transform(T: ArrayLike) -> FloatArray:
    """Euler pose(s) ``[x, y, z, a, b, g]`` of homogeneous transform(s); inverse of (A.4).

    Parameters
    ----------
    T : array-like, shape (..., 4, 4)
        Homogeneous transforms with bottom row ``[0, 0, 0, 1]``.

    Returns
    -------
    ndarray, shape (..., 6)
    """
    arr = _as_float(T, "T")
    if arr.ndim < 2 or arr.shape[-2:] != (4, 4):
        raise ShapeError(f"Expected T with shape (..., 4, 4) (homogeneous transform), got an "
                         f"array of shape {arr.shape}")
    check_finite(arr, "T")
    if np.any(np.abs(arr[..., 3, :] - [0.0, 0.0, 0.0, 1.0]) > MATRIX_TOLERANCE):
        raise RotationError(f"Expected T with bottom row [0, 0, 0, 1], got "
                            f"{arr.reshape(-1, 4, 4)[0, 3].tolist()} (first transform)")
    R = check_matrix(arr[..., :3, :3], "T[..., :3, :3]")
    return np.concatenate([arr[..., :3, 3], _euler_from_matrix(R)], axis=-1)


def random_matrix(rng: np.random.Generator, n: int | None = None) -> FloatArray:
    """Uniformly distributed random rotation matrix (matrices).

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of randomness.
    n : int or None, optional
        Number of samples; ``None`` returns a single matrix.

    Returns
    -------
    ndarray, shape (3, 3) or (n, 3, 3)
    """
    return _matrix_from_quaternion(random_quaternion(rng, n))
