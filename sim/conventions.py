"""The one module where quaternion order and pose formats are converted.

The project uses quaternions ``[w, x, y, z]`` (scalar first) and 7-vector poses
``[x, y, z, qw, qx, qy, qz]``. PyBullet uses ``(x, y, z, w)``; Pinocchio's ``Quaternion.coeffs()``
and ``SE3ToXYZQUAT`` are also x-first. Nothing else in ``sim/`` reorders quaternion components:
PyBullet poses go through :func:`pose7_from_bullet` / :func:`bullet_from_pose7`, and Pinocchio
poses cross as rotation matrices (``SE3.rotation``) through :func:`pose7_from_transform`, so
Pinocchio quaternions are never used.

API
---
``wxyz_from_xyzw(q)``, ``xyzw_from_wxyz(q)``: reorder, shape (..., 4).
``pose7_from_transform(T)`` (4, 4) -> (7,); ``transform_from_pose7(p)`` (7,) -> (4, 4).
``pose7_from_bullet(position, orientation_xyzw)`` -> (7,);
``bullet_from_pose7(p)`` -> (position tuple, orientation_xyzw tuple).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from skills.rotations import matrix_from_quaternion, quaternion_from_matrix
from skills.validation import check_array

FloatArray = NDArray[np.float64]

_XYZW_FROM_WXYZ = (1, 2, 3, 0)
_WXYZ_FROM_XYZW = (3, 0, 1, 2)


def wxyz_from_xyzw(q: ArrayLike) -> FloatArray:
    """Reorder quaternion(s) from PyBullet/Pinocchio ``(x, y, z, w)`` to ours ``[w, x, y, z]``.

    Parameters
    ----------
    q : array-like, shape (..., 4)

    Returns
    -------
    ndarray, shape (..., 4)
    """
    return np.asarray(q, dtype=np.float64)[..., list(_WXYZ_FROM_XYZW)]


def xyzw_from_wxyz(q: ArrayLike) -> FloatArray:
    """Reorder quaternion(s) from ours ``[w, x, y, z]`` to PyBullet ``(x, y, z, w)``.

    Parameters
    ----------
    q : array-like, shape (..., 4)

    Returns
    -------
    ndarray, shape (..., 4)
    """
    return np.asarray(q, dtype=np.float64)[..., list(_XYZW_FROM_WXYZ)]


def pose7_from_transform(T: ArrayLike) -> FloatArray:
    """7-vector pose ``[x, y, z, qw, qx, qy, qz]`` of a homogeneous transform.

    Parameters
    ----------
    T : array-like, shape (4, 4)
        ``A2B`` transform (rotation part orthonormal).

    Returns
    -------
    ndarray, shape (7,)
        Position (m) and unit quaternion with ``qw >= 0``.
    """
    T = check_array(T, "T", 2, (4, 4))
    return np.concatenate([T[:3, 3], quaternion_from_matrix(T[:3, :3])])


def transform_from_pose7(p: ArrayLike) -> FloatArray:
    """Homogeneous transform of a 7-vector pose ``[x, y, z, qw, qx, qy, qz]``.

    Parameters
    ----------
    p : array-like, shape (7,)

    Returns
    -------
    ndarray, shape (4, 4)
    """
    p = check_array(p, "pose", 1, (7,))
    T = np.eye(4)
    T[:3, :3] = matrix_from_quaternion(p[3:])
    T[:3, 3] = p[:3]
    return T


def pose7_from_bullet(position: Sequence[float], orientation_xyzw: Sequence[float]) -> FloatArray:
    """7-vector pose from a PyBullet ``(position, orientation)`` pair.

    Parameters
    ----------
    position : sequence of 3 floats
        m.
    orientation_xyzw : sequence of 4 floats
        PyBullet quaternion ``(x, y, z, w)``.

    Returns
    -------
    ndarray, shape (7,)
        ``[x, y, z, qw, qx, qy, qz]``.
    """
    return np.concatenate([np.asarray(position, dtype=np.float64),
                           wxyz_from_xyzw(orientation_xyzw)])


def bullet_from_pose7(p: ArrayLike) -> tuple[tuple[float, float, float],
                                             tuple[float, float, float, float]]:
    """PyBullet ``(position, orientation_xyzw)`` tuples of a 7-vector pose.

    Parameters
    ----------
    p : array-like, shape (7,)
        ``[x, y, z, qw, qx, qy, qz]``; the quaternion is normalised.

    Returns
    -------
    position : tuple of 3 floats
    orientation_xyzw : tuple of 4 floats
    """
    p = check_array(p, "pose", 1, (7,))
    q = p[3:] / np.linalg.norm(p[3:])
    x, y, z, w = (float(v) for v in xyzw_from_wxyz(q))
    return (float(p[0]), float(p[1]), float(p[2])), (x, y, z, w)
