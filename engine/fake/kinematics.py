"""The fake arm's kinematic stand-in: a linear, exactly invertible map between joints and pose.

This is **not** a robot model. It is a deterministic function chosen so that every Cartesian
target has exactly one minimum-norm joint solution and the round trip is exact:

* position of the flange in the base frame: ``p = p_home + J_p (q - q_home)``;
* orientation: ``R = exp([J_r (q - q_home)]) R_home`` (rotation vector applied in the base frame);

with a fixed 6x7 matrix ``J = [J_p; J_r]`` of full row rank. The inverse uses the
pseudo-inverse, so ``flange_in_base_from_q(q_from_flange_in_base(x)) == x`` for rotations
smaller than pi from ``R_home``. Joint limits are the Franka Panda datasheet values, so
trajectories that the real arm would refuse for limits are refused here too.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .poses import qconj, qmul, quaternion_from_rotvec, rotvec_from_quaternion

FloatArray = NDArray[np.float64]

JOINT_NAMES: tuple[str, ...] = tuple(f"panda_joint{i}" for i in range(1, 8))
#: Panda joint position limits [rad] and velocity limits [rad/s] (datasheet).
Q_MIN = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
Q_MAX = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
QD_MAX = np.array([2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61])
Q_HOME = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
#: Flange pose in the base frame at ``Q_HOME``: 0.5 m ahead, 0.5 m up, pointing down.
FLANGE_HOME_IN_BASE = np.array([0.5, 0.0, 0.5, 0.0, 1.0, 0.0, 0.0])

_J = np.zeros((6, 7))
_J[0, 0] = _J[1, 1] = _J[2, 2] = 0.8          # m/rad
_J[2, 3] = 0.3
_J[3, 4] = _J[4, 5] = _J[5, 6] = 1.0          # rad/rad
_J_PINV = np.linalg.pinv(_J)


def flange_in_base_from_q(q: FloatArray) -> FloatArray:
    """Flange pose (7,) in the base frame for joint positions ``q`` (7,) [rad]."""
    x = _J @ (q - Q_HOME)
    quat = qmul(quaternion_from_rotvec(x[3:]), FLANGE_HOME_IN_BASE[3:])
    return np.concatenate([FLANGE_HOME_IN_BASE[:3] + x[:3], quat])


def q_from_flange_in_base(pose: FloatArray) -> FloatArray:
    """Minimum-norm joint positions (7,) that put the flange at ``pose`` (7,) (base frame)."""
    w = rotvec_from_quaternion(qmul(pose[3:], qconj(FLANGE_HOME_IN_BASE[3:])))
    x = np.concatenate([pose[:3] - FLANGE_HOME_IN_BASE[:3], w])
    return Q_HOME + _J_PINV @ x


def limit_violation(q: FloatArray) -> str:
    """Empty when ``q`` (7,) is inside the joint limits, else which joint is outside and by how
    much."""
    low = Q_MIN - q
    high = q - Q_MAX
    worst = np.maximum(low, high)
    k = int(np.argmax(worst))
    if worst[k] <= 0.0:
        return ""
    return (f"{JOINT_NAMES[k]} at {q[k]:.3f} rad is outside [{Q_MIN[k]:.3f}, {Q_MAX[k]:.3f}] rad "
            f"by {worst[k]:.3f} rad")


def null_space_offset(q: FloatArray) -> FloatArray:
    """Part of ``q - Q_HOME`` (7,) that does not move the flange; adding it to
    :func:`q_from_flange_in_base` keeps the current redundancy (self-motion) unchanged."""
    return np.asarray(q - q_from_flange_in_base(flange_in_base_from_q(q)), dtype=np.float64)
