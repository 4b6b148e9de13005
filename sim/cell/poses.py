"""Small pose helpers of the simulated cell (Euler poses from cell.yaml, alignment errors).

Transforms are (4, 4) ``A2B`` matrices; 7-vector poses go through :mod:`sim.conventions`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from skills.rotations import matrix_from_euler_xyz, rotation_distance

FloatArray = NDArray[np.float64]


def transform_from_euler(p6: ArrayLike) -> FloatArray:
    """(4, 4) transform of an Euler pose ``[x, y, z, a, b, g]``, R = Rx(a) Ry(b) Rz(g) (A.4)."""
    v = np.asarray(p6, dtype=np.float64)
    T = np.eye(4)
    T[:3, :3] = matrix_from_euler_xyz(v[3:])
    T[:3, 3] = v[:3]
    return T


def translation(xyz: ArrayLike) -> FloatArray:
    """(4, 4) pure translation."""
    T = np.eye(4)
    T[:3, 3] = np.asarray(xyz, dtype=np.float64)
    return T


def rot_z(angle: float) -> FloatArray:
    """(4, 4) rotation about z by ``angle`` (rad)."""
    c, s = np.cos(angle), np.sin(angle)
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    return T


def alignment_error(A2W: FloatArray, B2W: FloatArray) -> tuple[float, float]:
    """Distance (m) and rotation angle (rad, A.16) between two frames."""
    d = float(np.linalg.norm(A2W[:3, 3] - B2W[:3, 3]))
    return d, float(rotation_distance(A2W[:3, :3], B2W[:3, :3]))
