"""Small unchecked pose kernels for the fake cell (poses ``[x, y, z, qw, qx, qy, qz]``).

Inputs are trusted (validated once at the fake's public boundary).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def qmul(p: FloatArray, q: FloatArray) -> FloatArray:
    """Hamilton product ``p q`` of two quaternions (4,)."""
    w1, x1, y1, z1 = p
    w2, x2, y2, z2 = q
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
                     w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                     w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def qconj(q: FloatArray) -> FloatArray:
    """Conjugate (inverse of a unit quaternion)."""
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def rotate(q: FloatArray, v: FloatArray) -> FloatArray:
    """Rotate vector ``v`` (3,) by unit quaternion ``q``."""
    return qmul(qmul(q, np.concatenate([[0.0], v])), qconj(q))[1:]


def rotvec_from_quaternion(q: FloatArray) -> FloatArray:
    """Rotation vector ``theta n`` (3,) of the shortest rotation, ``theta`` in [0, pi]."""
    if q[0] < 0.0:
        q = -q
    s = float(np.linalg.norm(q[1:]))
    if s < 1e-12:
        return 2.0 * q[1:]
    angle = 2.0 * np.arctan2(s, q[0])
    return q[1:] * (angle / s)


def quaternion_from_rotvec(w: FloatArray) -> FloatArray:
    """Unit quaternion of the rotation vector ``w`` (3,)."""
    angle = float(np.linalg.norm(w))
    if angle < 1e-12:
        return np.concatenate([[1.0], 0.5 * w]) / np.sqrt(1.0 + 0.25 * angle**2)
    return np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * w / angle])


def compose(a: FloatArray, b: FloatArray) -> FloatArray:
    """Pose ``a * b`` (b expressed in a's frame)."""
    return np.concatenate([a[:3] + rotate(a[3:], b[:3]), qmul(a[3:], b[3:])])


def invert(a: FloatArray) -> FloatArray:
    """Inverse pose."""
    qc = qconj(a[3:])
    return np.concatenate([-rotate(qc, a[:3]), qc])


def pose_error(a: FloatArray, b: FloatArray) -> tuple[float, float]:
    """Distance [m] and rotation angle [rad] between two poses."""
    dist = float(np.linalg.norm(a[:3] - b[:3]))
    dot = min(1.0, abs(float(np.dot(a[3:], b[3:]))))
    return dist, 2.0 * float(np.arccos(dot))


def axis_rotation(axis: FloatArray, angle: float) -> FloatArray:
    """Quaternion of a rotation by ``angle`` [rad] about the unit ``axis`` (3,)."""
    return np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * axis])

