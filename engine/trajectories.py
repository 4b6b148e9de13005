"""What an arm accepts as a trajectory command (:class:`engine.ports.Arm`), checked once.

``follow_joint_trajectory`` and ``follow_cartesian_trajectory`` refuse a command before
anything moves when its samples are malformed, when it does not start where the arm is, or
(joint space) when a sample leaves the joint limits or a step is faster than a joint may move.
Every implementation of the port -- the fake cell, the simulated cell, a hardware adapter --
calls these functions with its own limits and its own current state, so a command is refused
alike everywhere, with the same :class:`~engine.errors.DeviceError` message (what was expected,
what came, what to do).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import DeviceError

FloatArray = NDArray[np.float64]

#: How far the first joint sample may be from the current configuration [rad].
JOINT_START_TOLERANCE = 1e-3
#: How far the first pose may be from the current flange pose [m, rad].
POSE_START_TOLERANCE = (1e-3, 1e-2)
#: Deviation of a quaternion's norm from 1 that is still a unit quaternion.
UNIT_TOLERANCE = 1e-3
#: Slack of the position and velocity limits (rounding of the samples) [rad, rad/s].
LIMIT_SLACK = 1e-9


@dataclass(frozen=True)
class JointLimits:
    """The joint limits of an arm.

    Attributes
    ----------
    lower, upper : ndarray, shape (n_joints,)
        Position limits [rad].
    velocity : ndarray, shape (n_joints,)
        Speed limits [rad/s].
    """

    lower: FloatArray
    upper: FloatArray
    velocity: FloatArray


def _samples(values: ArrayLike, name: str, width: int, device: str) -> FloatArray:
    try:
        arr = np.array(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise DeviceError(f"{device}: expected {name} as an array of numbers, got "
                          f"{type(values).__name__}; nothing moved", device=device) from None
    if arr.ndim != 2 or arr.shape[1] != width or len(arr) < 2 or not np.all(np.isfinite(arr)):
        raise DeviceError(f"{device}: expected {name} of shape (K, {width}), K >= 2, finite, got "
                          f"shape {arr.shape}; nothing moved", device=device)
    return arr


def _times(t: ArrayLike, n: int, device: str) -> FloatArray:
    try:
        ta = np.array(t, dtype=np.float64)
    except (TypeError, ValueError):
        raise DeviceError(f"{device}: expected times as numbers, got {type(t).__name__}; "
                          "nothing moved", device=device) from None
    if ta.ndim != 1 or len(ta) != n or not np.all(np.isfinite(ta)):
        raise DeviceError(f"{device}: expected times of shape ({n},), finite, to match the "
                          f"samples, got shape {ta.shape}; nothing moved", device=device)
    if ta[0] < 0.0 or np.any(np.diff(ta) <= 0.0):
        raise DeviceError(f"{device}: expected times starting at >= 0 s and strictly "
                          "increasing; nothing moved", device=device)
    return ta


def check_joint_path(t: FloatArray, q: FloatArray, limits: JointLimits,
                     device: str = "arm") -> None:
    """Every sample of ``q`` (K, n) within the position limits and every step at times ``t``
    (K,) within the speed limits; DeviceError names the first sample and joint that is not.

    Also for joint paths an implementation derives itself (the IK knots of a Cartesian path).
    """
    bad = np.argwhere((q < limits.lower - LIMIT_SLACK) | (q > limits.upper + LIMIT_SLACK))
    if len(bad):
        k, j = (int(v) for v in bad[0])
        lo, hi = limits.lower[j], limits.upper[j]
        raise DeviceError(f"{device}: sample {k} puts joint {j + 1} at {q[k, j]:.4f} rad, "
                          f"outside its joint limits [{lo:.4f}, {hi:.4f}] rad; nothing moved",
                          device=device)
    v = np.abs(np.diff(q, axis=0)) / np.diff(t)[:, None]
    over = np.argwhere(v - limits.velocity > LIMIT_SLACK)
    if len(over):
        k, j = (int(x) for x in over[0])
        raise DeviceError(f"{device}: joint {j + 1} would move at {v[k, j]:.3f} rad/s between "
                          f"samples {k} and {k + 1}, above its limit "
                          f"{limits.velocity[j]:.3f} rad/s; slow the trajectory down",
                          device=device)


def check_joint_trajectory(t: ArrayLike, q: ArrayLike, q_now: FloatArray,
                           limits: JointLimits, device: str = "arm"
                           ) -> tuple[FloatArray, FloatArray]:
    """The command of :meth:`Arm.follow_joint_trajectory`, checked: ``(t, q)`` as arrays.

    Parameters
    ----------
    t : array-like, shape (K,)
        Times [s] from now, >= 0, strictly increasing.
    q : array-like, shape (K, n_joints)
        Joint positions [rad]; ``q[0]`` within :data:`JOINT_START_TOLERANCE` of ``q_now``.
    q_now : ndarray, shape (n_joints,)
        The arm's configuration.
    limits : JointLimits
    device : str
        Device name for the message and the error.

    Raises
    ------
    DeviceError
        Nothing moved; the message says what is wrong.
    """
    qa = _samples(q, "q", len(q_now), device)
    ta = _times(t, len(qa), device)
    err = float(np.max(np.abs(qa[0] - q_now)))
    if err > JOINT_START_TOLERANCE:
        raise DeviceError(f"{device}: q[0] is {err:.4f} rad from the current configuration "
                          f"(tolerance {JOINT_START_TOLERANCE} rad); start the trajectory "
                          "where the arm is (arm.state().q)", device=device)
    check_joint_path(ta, qa, limits, device)
    return ta, qa


def check_cartesian_trajectory(t: ArrayLike, poses: ArrayLike,
                               offset: Callable[[FloatArray], tuple[float, float]],
                               device: str = "arm") -> tuple[FloatArray, FloatArray]:
    """The command of :meth:`Arm.follow_cartesian_trajectory`, checked: ``(t, poses)`` as
    arrays, the quaternions normalised.

    Parameters
    ----------
    t : array-like, shape (K,)
        Times [s] from now, >= 0, strictly increasing.
    poses : array-like, shape (K, 7)
        Flange poses ``[x, y, z, qw, qx, qy, qz]``, unit quaternions.
    offset : callable
        ``offset(pose)``: distance [m] and angle [rad] of a pose (7,) from the current flange
        pose, measured by the implementation (it knows where its flange is); ``poses[0]`` must
        be within :data:`POSE_START_TOLERANCE`.
    device : str

    Raises
    ------
    DeviceError
        Nothing moved; the message says what is wrong.
    """
    pa = _samples(poses, "poses", 7, device)
    ta = _times(t, len(pa), device)
    norms = np.linalg.norm(pa[:, 3:], axis=1)
    if np.any(np.abs(norms - 1.0) > UNIT_TOLERANCE):
        k = int(np.argmax(np.abs(norms - 1.0)))
        raise DeviceError(f"{device}: expected unit quaternions in poses[:, 3:], got norm "
                          f"{norms[k]:.4f} at sample {k}; nothing moved", device=device)
    pa[:, 3:] /= norms[:, None]
    d, a = offset(pa[0])
    if d > POSE_START_TOLERANCE[0] or a > POSE_START_TOLERANCE[1]:
        raise DeviceError(f"{device}: the first pose is {1000 * d:.1f} mm / {a:.3f} rad from the "
                          f"flange (tolerance {1000 * POSE_START_TOLERANCE[0]:.0f} mm, "
                          f"{POSE_START_TOLERANCE[1]} rad); start the trajectory at "
                          "arm.state().tool_pose", device=device)
    return ta, pa
