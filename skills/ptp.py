"""Point-to-point motion profiles of the robot controller (thesis A.2.1-A.2.2).

- :func:`trapezoidal_profile`: synchronised joint-space motion with a trapezoidal velocity
  profile (A.17-A.19).
- :func:`minimum_jerk`: fifth-order polynomial between two vectors (A.21-A.28).
- :func:`minimum_jerk_pose`: straight-line minimum-jerk position plus SLERP orientation timed by
  the same polynomial (A.20, A.29-A.37).

Profiles are pure functions of time; samples outside ``[0, T]`` hold the end points at rest.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import LimitError, ShapeError
from .quaternions import (
    _CONJ,
    _compact_from_quaternion,
    _multiply,
    _pick_closest,
    _slerp,
    _slerp_angular_velocity,
    check_quaternion,
)
from .trajectory import Trajectory
from .validation import check_positive, check_times, check_vector

FloatArray = NDArray[np.float64]


def _check_limit(value: ArrayLike, name: str, n_dims: int) -> FloatArray:
    """A positive limit per joint; a number applies to every joint."""
    if np.ndim(value) == 0:
        arr = np.full(n_dims, check_vector(np.atleast_1d(value), name)[0])
    else:
        arr = check_vector(value, name, n_dims)
    if np.any(arr <= 0.0):
        k = int(np.argmax(arr <= 0.0))
        raise LimitError(f"Expected {name} > 0 for every joint, got {float(arr[k])} for joint {k}; "
                         f"give the magnitude of the limit (the sign follows the motion)")
    return arr


@dataclass(frozen=True, eq=False)
class TrapezoidalProfile:
    """Synchronised trapezoidal-velocity motion of d joints (A.17-A.19).

    All joints share the phase times: accelerate on ``[0, t_acc]``, cruise on
    ``[t_acc, T - t_acc]``, decelerate on ``[T - t_acc, T]``; ``t_acc = T / 2`` is the
    triangular case (no cruise). Build it with :func:`trapezoidal_profile`.

    Attributes
    ----------
    q_start, q_goal : ndarray, shape (d,)
        Start and goal joint positions [rad or m].
    duration : float
        Motion time ``T`` [s] (0 when start equals goal).
    t_acc : float
        Length of the acceleration (and of the deceleration) phase ``t_c`` [s] (A.17).
    velocity : ndarray, shape (d,)
        Signed cruise (peak) velocity of each joint [unit/s].
    acceleration : ndarray, shape (d,)
        Signed acceleration of each joint during the first phase [unit/s^2].
    """

    q_start: FloatArray
    q_goal: FloatArray
    duration: float
    t_acc: float
    velocity: FloatArray
    acceleration: FloatArray

    def sample(self, t: ArrayLike) -> Trajectory:
        """Positions, velocities and accelerations at times ``t``.

        Parameters
        ----------
        t : array-like, shape (K,)
            Strictly increasing times [s]. Times outside ``[0, T]`` give the start or goal at
            rest (zero velocity and acceleration).

        Returns
        -------
        Trajectory
            ``y, yd, ydd`` of shape (K, d).
        """
        return _sample_trapezoid(self, check_times(t))


def _sample_trapezoid(p: TrapezoidalProfile, t: FloatArray) -> Trajectory:
    T, tc = p.duration, p.t_acc
    q0, q1, V, A = p.q_start, p.q_goal, p.velocity, p.acceleration
    if T == 0.0:
        y = np.broadcast_to(q0, (t.size, q0.size)).copy()
        return Trajectory(t=t, y=y, yd=np.zeros_like(y), ydd=np.zeros_like(y))
    tt = np.clip(t, 0.0, T)[:, None]
    acc = tt <= tc
    dec = tt >= T - tc
    td = T - tt
    y = np.where(acc, q0 + 0.5 * A * tt**2,
                 np.where(dec, q1 - 0.5 * A * td**2, q0 + V * (tt - 0.5 * tc)))   # (A.19)
    yd = np.where(acc, A * tt, np.where(dec, A * td, V))
    ydd = np.where(acc, A, np.where(dec, -A, 0.0))
    outside = ((t < 0.0) | (t > T))[:, None]
    yd = np.where(outside, 0.0, yd)
    ydd = np.where(outside, 0.0, ydd)
    return Trajectory(t=t, y=y, yd=yd, ydd=ydd)


def trapezoidal_profile(q_start: ArrayLike, q_goal: ArrayLike, v_max: ArrayLike,
                        a_max: ArrayLike) -> TrapezoidalProfile:
    """Fastest synchronised trapezoidal motion from ``q_start`` to ``q_goal`` (A.17-A.19).

    Every joint uses the same phase times ``t_c`` and ``T``, so all joints start, stop
    accelerating, start braking and arrive together; each joint ``i`` then moves with
    ``V_i = dq_i / (T - t_c)`` and ``A_i = V_i / t_c``. Among such profiles the function picks
    the shortest ``T`` with ``|V_i| <= v_max_i`` and ``|A_i| <= a_max_i`` for every joint:
    with ``tau_v = max |dq_i| / v_max_i`` and ``P = max |dq_i| / a_max_i``,

    - ``tau_v**2 >= P`` (room to cruise): ``T = tau_v + P / tau_v``, ``t_c = P / tau_v``;
    - otherwise (triangular, which (A.18) silently excludes): ``T = 2 sqrt(P)``,
      ``t_c = T / 2``.

    For one joint this is (A.17-A.18), ``t_c = v / a``, ``T = t_c + |dq| / v``, and the
    triangular ``T = 2 sqrt(|dq| / a)`` with peak velocity ``sqrt(a |dq|)``. With several
    joints ``T`` is the slowest joint's own time unless another joint needs a longer
    acceleration phase, in which case the common profile is slower so no limit is exceeded.
    Joints with zero displacement stay put.

    Parameters
    ----------
    q_start, q_goal : array-like, shape (d,)
        Start and goal joint positions.
    v_max, a_max : float or array-like, shape (d,)
        Positive velocity and acceleration limits (magnitudes; signs follow the motion).

    Returns
    -------
    TrapezoidalProfile
    """
    q0 = check_vector(q_start, "q_start")
    q1 = check_vector(q_goal, "q_goal", q0.size)
    v = _check_limit(v_max, "v_max", q0.size)
    a = _check_limit(a_max, "a_max", q0.size)
    dq = q1 - q0
    dist = np.abs(dq)
    tau_v = float(np.max(dist / v, initial=0.0))
    P = float(np.max(dist / a, initial=0.0))
    if P == 0.0:
        zero = np.zeros_like(q0)
        return TrapezoidalProfile(q0, q1, 0.0, 0.0, zero, zero.copy())
    if tau_v * tau_v >= P:
        tau, tc = tau_v, P / tau_v
    else:
        tau = tc = float(np.sqrt(P))
    V = dq / tau
    return TrapezoidalProfile(q0, q1, tau + tc, tc, V, V / tc)


def _times_with_step(duration: float, dt: float) -> FloatArray:
    n = int(np.ceil(duration / dt - 1e-9))
    t = np.arange(n + 1, dtype=np.float64) * dt
    t[-1] = duration
    return t


def trapezoidal_trajectory(q_start: ArrayLike, q_goal: ArrayLike, v_max: ArrayLike,
                           a_max: ArrayLike, dt: float) -> Trajectory:
    """Sample :func:`trapezoidal_profile` every ``dt`` seconds from 0 to ``T`` inclusive.

    Parameters
    ----------
    q_start, q_goal : array-like, shape (d,)
        Start and goal joint positions.
    v_max, a_max : float or array-like, shape (d,)
        Positive velocity and acceleration limits.
    dt : float
        Sample period [s]. The last step is shorter when ``T`` is not a multiple of ``dt``, so
        the samples end exactly at ``T``; a zero-length motion gives one sample at ``t = 0``.

    Returns
    -------
    Trajectory
        ``t`` (K,), ``y, yd, ydd`` (K, d).
    """
    dt = check_positive(dt, "dt")
    profile = trapezoidal_profile(q_start, q_goal, v_max, a_max)
    if profile.duration == 0.0:
        return _sample_trapezoid(profile, np.zeros(1))
    return _sample_trapezoid(profile, _times_with_step(profile.duration, dt))


def _minimum_jerk_timing(t: FloatArray, duration: float
                         ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``s(t) = 6u^5 - 15u^4 + 10u^3`` with ``u = t/T`` clipped to [0, 1] (A.28, A.33)."""
    u = np.clip(t / duration, 0.0, 1.0)
    s = u**3 * (10.0 + u * (-15.0 + 6.0 * u))
    sd = 30.0 * u**2 * (1.0 - u) ** 2 / duration
    sdd = 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u) / duration**2
    return s, sd, sdd


def minimum_jerk(y_start: ArrayLike, y_goal: ArrayLike, duration: float, t: ArrayLike
                 ) -> Trajectory:
    """Minimum-jerk motion between two vectors, at rest at both ends (A.21-A.28).

    Parameters
    ----------
    y_start, y_goal : array-like, shape (d,)
        Start and goal.
    duration : float
        Travel time ``T`` [s], > 0.
    t : array-like, shape (K,)
        Strictly increasing sample times [s]; outside ``[0, T]`` the ends are held at rest.

    Returns
    -------
    Trajectory
        ``y = y0 + (y1 - y0) s(t)`` and its derivatives, shape (K, d). The peak speed is
        ``1.875 |y1 - y0| / T`` at ``t = T/2``.
    """
    y0 = check_vector(y_start, "y_start")
    y1 = check_vector(y_goal, "y_goal", y0.size)
    T = check_positive(duration, "duration")
    t_arr = check_times(t)
    s, sd, sdd = _minimum_jerk_timing(t_arr, T)
    dy = y1 - y0
    return Trajectory(t=t_arr, y=y0 + s[:, None] * dy, yd=sd[:, None] * dy,
                      ydd=sdd[:, None] * dy)


@dataclass(frozen=True, eq=False)
class PoseTrajectory:
    """Sampled Cartesian motion: position, orientation and their derivatives.

    Attributes
    ----------
    t : ndarray, shape (K,)
        Time stamps [s].
    pose : ndarray, shape (K, 7)
        ``[x, y, z, qw, qx, qy, qz]``: position [m] and unit quaternion, continuous in sign.
    velocity, acceleration : ndarray, shape (K, 3)
        Linear velocity [m/s] and acceleration [m/s^2] in the base frame.
    angular_velocity, angular_acceleration : ndarray, shape (K, 3)
        Angular velocity [rad/s] and acceleration [rad/s^2] in the base frame.
    """

    t: FloatArray
    pose: FloatArray
    velocity: FloatArray
    acceleration: FloatArray
    angular_velocity: FloatArray
    angular_acceleration: FloatArray


def _check_pose(p: ArrayLike, name: str) -> FloatArray:
    arr = check_vector(p, name)
    if arr.size != 7:
        raise ShapeError(f"Expected {name} with shape (7,) as [x, y, z, qw, qx, qy, qz], got an "
                         f"array of shape {arr.shape}")
    return np.concatenate([arr[:3], check_quaternion(arr[3:], f"{name}[3:]")])


def minimum_jerk_pose(start_pose: ArrayLike, goal_pose: ArrayLike, duration: float,
                      t: ArrayLike) -> PoseTrajectory:
    """Minimum-jerk straight line with SLERP orientation (A.20-A.37).

    Position follows (A.28); orientation follows the shortest-path SLERP (A.29-A.32) with
    the same timing ``s(t)`` (A.33), so both arrive together and at rest. The angular
    velocity is (A.34-A.37); its direction is constant, so the angular acceleration is
    ``sdd(t)`` times the rotation vector ``log(q_f q_i*)``.

    Parameters
    ----------
    start_pose, goal_pose : array-like, shape (7,)
        ``[x, y, z, qw, qx, qy, qz]``; quaternions within tolerance of unit length are
        normalised.
    duration : float
        Travel time ``T`` [s], > 0.
    t : array-like, shape (K,)
        Strictly increasing sample times [s]; outside ``[0, T]`` the ends are held at rest.

    Returns
    -------
    PoseTrajectory
        Starts exactly at ``start_pose``; ends at the goal position and at the goal
        orientation (as the goal quaternion or its negative, whichever is nearer the start).
    """
    p0 = _check_pose(start_pose, "start_pose")
    p1 = _check_pose(goal_pose, "goal_pose")
    T = check_positive(duration, "duration")
    t_arr = check_times(t)
    s, sd, sdd = _minimum_jerk_timing(t_arr, T)
    dx = p1[:3] - p0[:3]
    q0, q1 = p0[3:], _pick_closest(p1[3:], p0[3:])
    omega_path = _compact_from_quaternion(_multiply(q1, q0 * _CONJ))   # log(q_f q_i*), (3,)
    pose = np.concatenate([p0[:3] + s[:, None] * dx, _slerp(q0, q1, s)], axis=1)
    return PoseTrajectory(
        t=t_arr, pose=pose, velocity=sd[:, None] * dx, acceleration=sdd[:, None] * dx,
        angular_velocity=_slerp_angular_velocity(q0, q1, s, sd),
        angular_acceleration=sdd[:, None] * omega_path)
