"""Metrics of a simulated task execution (thesis 3.2.2): cycle time and the total sum of torques.

The total sum of torques is (3.24)

    E = sum_{k=1..T} || tau(t_k) ||

with the Euclidean norm of the joint-torque vector at each of the T samples, and (3.25)

    tau(t_k) = M(q) qdd + Q(q, qd) qd + f_fric(qd) + g(q) + J(q)^T f_ext

evaluated here with Pinocchio's RNEA (:meth:`sim.robot.RobotModel.torques_along`, which takes
the external wrench) plus the identified joint friction (:meth:`RobotModel.friction_torques`).
The executed joint positions are recorded at every control tick of the run; since ticks need
not be uniform and (3.24) sums samples, they are first resampled on a uniform grid of step
``dt`` (linear interpolation), then ``qd`` and ``qdd`` come from central finite differences
(:func:`numpy.gradient`). E therefore depends on ``dt``; :func:`torque_sum` also returns the
sample-rate independent ``E * dt`` (N m s), the time integral of ||tau||.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from engine.errors import BadInput

__all__ = ["DEFAULT_DT", "torque_sum", "uniform_joint_trajectory"]

FloatArray = NDArray[np.float64]
#: Sampling step of the torque metric (s): the physics time step of the default cell.
DEFAULT_DT = 0.01


def uniform_joint_trajectory(t: ArrayLike, q: ArrayLike, dt: float = DEFAULT_DT
                             ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Resample recorded joint positions on a uniform grid and differentiate.

    Parameters
    ----------
    t : array-like, shape (K,)
        Sample times (s), non-decreasing (repeated times keep the last sample).
    q : array-like, shape (K, n)
        Joint positions (rad).
    dt : float
        Grid step (s).

    Returns
    -------
    tu : ndarray, shape (T,)
    qu, qd, qdd : ndarray, shape (T, n)
        rad, rad/s, rad/s^2.
    """
    ta = np.asarray(t, dtype=np.float64)
    qa = np.asarray(q, dtype=np.float64)
    if ta.ndim != 1 or qa.ndim != 2 or qa.shape[0] != ta.size or ta.size < 1:
        raise BadInput(f"Expected t (K,) and q (K, n) with K >= 1, got {ta.shape}, {qa.shape}")
    if dt <= 0 or np.any(np.diff(ta) < 0):
        raise BadInput(f"Expected dt > 0 and non-decreasing times, got dt={dt}")
    keep = np.append(np.diff(ta) > 0, True)
    ta, qa = ta[keep], qa[keep]
    n = int(np.floor((ta[-1] - ta[0]) / dt + 1e-9)) + 1
    tu = ta[0] + dt * np.arange(n)
    if ta.size == 1:
        qu = np.repeat(qa, n, axis=0)
    else:
        qu = np.stack([np.interp(tu, ta, qa[:, j]) for j in range(qa.shape[1])], axis=1)
    if n < 3:
        zero = np.zeros_like(qu)
        return tu, qu, zero, zero.copy()
    qd = np.gradient(qu, dt, axis=0)
    qdd = np.gradient(qd, dt, axis=0)
    return tu, qu, qd, qdd


def torque_sum(model: Any, t: ArrayLike, q: ArrayLike, *, wrenches: ArrayLike | None = None,
               dt: float = DEFAULT_DT, friction: bool = True) -> dict[str, float]:
    """Total sum of torques (3.24) of a recorded joint trajectory, torques by (3.25).

    Parameters
    ----------
    model : sim.robot.RobotModel
    t : array-like, shape (K,)
        Sample times (s).
    q : array-like, shape (K, 7)
        Executed joint positions (rad).
    wrenches : array-like, shape (K, 6), optional
        External wrench on the robot at the tool (N, N m, base axes) at each recorded sample
        (resampled like ``q``); None where the simulation reports none.
    dt : float
        Uniform resampling step (s).
    friction : bool
        Add ``f_fric(qd)`` of (3.25).

    Returns
    -------
    dict
        ``torque_sum`` E (N m, sum over the T samples of ||tau||_2), ``torque_integral``
        E dt (N m s), ``samples`` T, ``peak_torque`` max_k ||tau(t_k)||_2 (N m).
    """
    tu, qu, qd, qdd = uniform_joint_trajectory(t, q, dt)
    w = None
    if wrenches is not None:
        wa = np.asarray(wrenches, dtype=np.float64)
        ta = np.asarray(t, dtype=np.float64)
        w = np.stack([np.interp(tu, ta, wa[:, j]) for j in range(6)], axis=1)
    tau = np.asarray(model.torques_along(qu, qd, qdd, wrenches=w), dtype=np.float64)
    if friction:
        tau = tau + np.stack([model.friction_torques(v) for v in qd])
    norms = np.linalg.norm(tau, axis=1)
    e = float(norms.sum())
    return {"torque_sum": e, "torque_integral": e * dt, "samples": int(tu.size),
            "peak_torque": float(norms.max())}
