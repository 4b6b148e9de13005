"""Pure functions behind :class:`skills.aldmp.ALDMP`: fit, exact path and time law.

Inputs are trusted (the class validates at its public boundary). See :mod:`skills.aldmp` for
the equations and the design choices.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ._lti import integrate
from .arclength import arc_derivatives_unchecked
from .basis import RBFBasis
from .dmp import amplitude_factor
from .speed_profile import (
    floored_speed,
    grid_design,
    hermite,
    quadrature_weights,
    speed_weights_from_samples,
    time_from_arc,
)

FloatArray = NDArray[np.float64]

#: Default arc step ``delta`` of the derivative rule (3.41), as a fraction of ``L``.
ARC_STEP_FRACTION = 0.01
#: Points of the uniform arc-length grid on which paths and time laws are integrated.
N_GRID = 4001


def aldmp_fit_parameters(t: FloatArray, y: FloatArray, sdot: FloatArray, s: FloatArray,
                         n_weights: int, n_speed_weights: int, arc_step: float, alpha_z: float,
                         beta_z: float, alpha_x: float, scaling: str, speed_fit: str
                         ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Forcing weights, speed weights and start tangent of one demonstration (trusted input).

    Parameters
    ----------
    t : ndarray, shape (K,)
        Time stamps [s].
    y : ndarray, shape (K, d)
        Positions.
    sdot, s : ndarray, shape (K,)
        Speeds and arc length from :func:`skills.arclength.speeds_and_arc_length`.
    n_weights, n_speed_weights : int
        Kernels N of the forcing term and M of the speed profile.
    arc_step : float
        ``delta`` of (3.41), in the units of ``y``.
    alpha_z, beta_z, alpha_x : float
        Gains.
    scaling : {"none", "amplitude"}
        Amplitude factor of the forcing term.
    speed_fit : {"time", "thesis"}
        Criterion of :func:`skills.speed_profile.speed_weights_from_samples`.

    Returns
    -------
    weights : ndarray, shape (N, d)
    speed_weights : ndarray, shape (M,)
    start_tangent : ndarray, shape (d,)
        Unit tangent ``y'(0)``.
    """
    length = float(s[-1])
    yp, ypp = arc_derivatives_unchecked(s, y, arc_step)
    x = np.exp(-alpha_x * s / length)
    goal = y[-1]
    f = length * length * ypp - alpha_z * (beta_z * (goal - y) - length * yp)   # (3.35)
    if scaling == "amplitude":
        f = f / (goal - y[0])                                                     # (3.44)
    q = np.sqrt(quadrature_weights(s))
    p = RBFBasis(n_weights, alpha_x).design(x)
    weights = np.linalg.lstsq(p * q[:, None], f * q[:, None], rcond=None)[0]
    ps = p if n_speed_weights == n_weights else RBFBasis(n_speed_weights, alpha_x).design(x)
    speed_weights = speed_weights_from_samples(t, s, sdot, x, ps, speed_fit)
    tangent = yp[0] / np.linalg.norm(yp[0])
    return weights, speed_weights, tangent


def aldmp_path(weights: FloatArray, start: FloatArray, goal: FloatArray, tangent: FloatArray,
               length: float, alpha_z: float, beta_z: float, alpha_x: float, scaling: str,
               n_grid: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Exact path of (3.30)-(3.32) on a uniform grid of normalised arc length (trusted input).

    Returns
    -------
    u : ndarray, shape (n_grid,)
        ``s / L`` from 0 to 1.
    y : ndarray, shape (n_grid, d)
        Positions.
    z : ndarray, shape (n_grid, d)
        ``z = L y' = dy/du``.
    """
    u = np.linspace(0.0, 1.0, n_grid)
    f = grid_design(n_grid, weights.shape[0], alpha_x) @ weights
    w = f * amplitude_factor(start, goal, scaling) + alpha_z * beta_z * goal
    y, z = integrate(w, start, length * tangent, alpha_z, beta_z, 1.0 / (n_grid - 1))
    return u, y, z


def aldmp_time_law(speed_weights: FloatArray, length: float, alpha_x: float, n_grid: int
                   ) -> tuple[FloatArray, FloatArray]:
    """Time ``t(u)`` [s] and floored speed ``sdot`` [unit/s] on the uniform grid of ``n_grid``
    points ``u = s / L`` in [0, 1]; both shape (n_grid,)."""
    sdot, _ = floored_speed(1.0 + grid_design(n_grid, speed_weights.size, alpha_x)
                            @ speed_weights)
    return time_from_arc(np.linspace(0.0, 1.0, n_grid), sdot, length), sdot


def aldmp_rollout(path: tuple[FloatArray, FloatArray, FloatArray], t_grid: FloatArray,
                  sdot: FloatArray, length: float, dt: float) -> tuple[FloatArray, FloatArray]:
    """Sample a path at ``t = k dt`` given its time law (trusted input).

    The last sample is the first ``k dt >= t_grid[-1]`` and holds the end of the path.
    """
    u, y, z = path
    end = float(t_grid[-1])
    n = max(1, math.ceil(end / dt - 1e-9))
    t = np.arange(n + 1, dtype=np.float64) * dt
    uq = hermite(t_grid, u, sdot / length, np.minimum(t, end))   # du/dt = sdot / L
    return t, hermite(u, y, z, np.clip(uq, 0.0, 1.0))
