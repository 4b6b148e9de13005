"""Speed profile ``sdot(x)`` of an arc-length DMP and the time law it defines (3.48)-(3.51).

The AL-DMP path ``y(s)`` carries no timing. The demonstrated speed ``sdot = ds/dt`` is encoded
as its own function of the phase ``x = exp(-alpha_x s / L)`` (3.48),

    sdot(x) = 1 + x sum_i v_i Psi_i(x) / sum_i Psi_i(x),

with M kernels placed by (3.46)-(3.47). Beyond the demonstration (``x -> 0``) the speed tends
to 1. The time law follows from ``ds/dt = sdot(x(s))``: ``t(s) = int_0^s du / sdot``.

Floor: the fitted ``sdot`` of a point-to-point demonstration is close to zero (and may dip
below it) at the two ends, where ``ds/dt = sdot`` would stall or run backwards. Every
reproduction therefore uses ``max(sdot, SPEED_FLOOR_FRACTION * peak)``, with ``peak`` the
largest fitted speed on ``[0, L]``; the value was chosen by measurement (see the AL-DMP module
docstring).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import cumulative_simpson

from .basis import RBFBasis
from .errors import SkillsError

FloatArray = NDArray[np.float64]

#: Reproductions never move slower than this fraction of the peak fitted speed.
SPEED_FLOOR_FRACTION = 0.01
#: Largest number of Levenberg-Marquardt iterations of the "time" speed fit.
SPEED_FIT_ITERATIONS = 5
#: Weight of the speed-shape residuals against the time residuals in the "time" speed fit.
SPEED_SHAPE_WEIGHT = 1.0
#: Speed-fit criteria of :func:`speed_weights_from_samples`.
SPEED_FITS = ("time", "thesis")


def grid_design(n_grid: int, n_basis: int, alpha_x: float) -> FloatArray:
    """Read-only regressor matrix (n_grid, n_basis) on the uniform grid ``u = s / L`` in
    [0, 1] (cached: every roll-out of every primitive with the same N uses it)."""
    return _grid_design(int(n_grid), int(n_basis), float(alpha_x))


@lru_cache(maxsize=32)
def _grid_design(n_grid: int, n_basis: int, alpha_x: float) -> FloatArray:
    design = RBFBasis(n_basis, alpha_x).design(np.exp(-alpha_x * np.linspace(0.0, 1.0, n_grid)))
    design.setflags(write=False)
    return design


def speed_weights_linear(t: FloatArray, sdot: FloatArray, x: FloatArray,
                         design: FloatArray) -> FloatArray:
    """Least-squares speed weights ``v`` (M,) of (3.49)-(3.51); inputs are trusted.

    Solves ``H v = u`` with ``u_k = (sdot_k - 1) / x_k`` and ``H_ki = Psi_i(x_k) / sum Psi``
    (3.51), each row weighted by the trapezoidal quadrature weight of its time stamp, so the
    fit does not depend on how densely (or unevenly) the demonstration was sampled in time.

    Parameters
    ----------
    t : ndarray, shape (K,)
        Time stamps [s].
    sdot : ndarray, shape (K,)
        Demonstrated speeds [unit/s].
    x : ndarray, shape (K,)
        Phase ``exp(-alpha_x s_k / L)`` at the samples.
    design : ndarray, shape (K, M)
        Regressors ``Psi_i(x_k) x_k / sum Psi`` of the M speed kernels (3.48).
    """
    h = design / x[:, None]
    u = (sdot - 1.0) / x
    q = np.sqrt(quadrature_weights(t))
    return np.asarray(np.linalg.lstsq(h * q[:, None], u * q, rcond=None)[0], dtype=np.float64)


def _cumulative_trapezoid(f: FloatArray, s: FloatArray) -> FloatArray:
    """``int_{s_0}^{s_k} f ds`` for every k, along axis 0 of ``f`` (K,) or (K, M)."""
    ds = np.diff(s)
    if f.ndim == 2:
        ds = ds[:, None]
    out = np.zeros_like(f)
    np.cumsum(0.5 * (f[1:] + f[:-1]) * ds, axis=0, out=out[1:])
    return out


def speed_weights_from_samples(t: FloatArray, s: FloatArray, sdot: FloatArray,
                               x: FloatArray, design: FloatArray, method: str = "time",
                               iterations: int = SPEED_FIT_ITERATIONS) -> FloatArray:
    """Speed weights ``v`` (M,) of (3.48) fitted to a demonstration; inputs are trusted.

    ``method="thesis"`` is the linear least-squares fit of the speeds (3.49)-(3.51), see
    :func:`speed_weights_linear`. ``method="time"`` (default) starts from it and refines
    ``v`` by Levenberg-Marquardt so that the time law of the model matches the demonstration
    while the speed keeps its demonstrated shape: it minimises
    ``[sum_k dt_k (t(s_k) - t_k)^2 + T (t(L) - T)^2] / T^2
    + w_s^2 sum_k dt_k (sdot(x_k) - sdot_k)^2 / (T peak^2)``, with
    ``t(s) = int_0^s ds' / max(sdot(x(s')), floor)`` by the trapezoidal rule over the sample
    arc lengths and ``dt_k`` the time quadrature weights. The reason: a point-to-point
    demonstration spends a large share of its time in the first and last percent of its path,
    where the speed rises like ``s^(2/3)`` (minimum jerk) and no smooth M-kernel profile can
    follow it; the linear fit overestimates the speed there and the reproduction finishes
    early (measured, M = 20: -3.6 % for a minimum-jerk timing, -6.4 % for the nonlinear
    re-timing of Fig. 3.6). Fitting the time alone reproduces the duration to within 0.2 % but
    lets the speed ripple by up to 19 % of its peak where the kernels chase the steep ends; the
    speed-shape term (``w_s`` = :data:`SPEED_SHAPE_WEIGHT` = 1) keeps the duration within 0.3 %
    and the ripple within 6 % of the peak (7-DoF minimum-jerk demonstration, M = 20).

    Parameters
    ----------
    t, s, sdot, x : ndarray, shape (K,)
        Time stamps [s], arc length [unit], speeds [unit/s] and phase at the samples.
    design : ndarray, shape (K, M)
        Regressors of the M speed kernels at ``x`` (``RBFBasis(M, alpha_x).design(x)``).
    method : {"time", "thesis"}
        Fit criterion, see above.
    iterations : int
        Largest number of Levenberg-Marquardt iterations.
    """
    v = speed_weights_linear(t, sdot, x, design)
    if method == "thesis":
        return v
    n_speed_weights = design.shape[1]
    target = t - t[0]
    duration = float(target[-1])
    q = quadrature_weights(t)
    q[-1] += duration
    sq_t = np.sqrt(q) / duration            # time residuals relative to the duration
    peak = float(np.max(sdot))
    if not peak > 0.0:
        return v
    # Speed residuals relative to the peak speed, weighted by time (as the thesis fit).
    sq_s = SPEED_SHAPE_WEIGHT * np.sqrt(quadrature_weights(t) / duration) / peak

    def residual(v: FloatArray) -> tuple[FloatArray, FloatArray, float]:
        sd = 1.0 + design @ v
        floor = SPEED_FLOOR_FRACTION * max(float(sd.max()), 0.0)
        sd_f = np.maximum(sd, floor)
        r_t = (_cumulative_trapezoid(1.0 / sd_f, s) - target) * sq_t
        r_s = (sd - sdot) * sq_s
        return np.concatenate([r_t, r_s]), sd_f, floor

    r, sd_f, floor = residual(v)
    if floor <= 0.0:
        return v
    cost = float(r @ r)
    damping = 1e-3
    eye = np.eye(n_speed_weights)
    jac_s = design * sq_s[:, None]
    for _ in range(iterations):
        active = (sd_f > floor) / (sd_f * sd_f)
        jac_t = -_cumulative_trapezoid(design * active[:, None], s) * sq_t[:, None]
        jac = np.vstack([jac_t, jac_s])
        hess = jac.T @ jac
        grad = jac.T @ r
        scale = np.diag(hess) + 1e-12 * float(np.trace(hess)) / n_speed_weights
        improved = False
        while damping < 1e8:
            step = np.linalg.solve(hess + damping * scale * eye, -grad)
            r_new, sd_new, floor_new = residual(v + step)
            cost_new = float(r_new @ r_new)
            if floor_new > 0.0 and cost_new < cost:
                improved = True
                break
            damping *= 10.0
        if not improved:
            break
        v = v + step
        gain = (cost - cost_new) / cost
        r, sd_f, floor, cost = r_new, sd_new, floor_new, cost_new
        damping = max(damping / 3.0, 1e-9)
        if gain < 1e-6:
            break
    return v


def quadrature_weights(s: FloatArray) -> FloatArray:
    """Trapezoidal weights of samples ``s`` (K,): ``(s[k+1] - s[k-1]) / 2``, halves at the ends."""
    q = np.empty_like(s)
    if s.size == 1:
        q[0] = 1.0
        return q
    ds = np.diff(s)
    q[0] = 0.5 * ds[0]
    q[-1] = 0.5 * ds[-1]
    q[1:-1] = 0.5 * (ds[1:] + ds[:-1])
    return q


def speed_from_phase(x: FloatArray, speed_weights: FloatArray, alpha_x: float) -> FloatArray:
    """Speed ``sdot(x)`` (3.48) at phases ``x`` (K,), shape (K,) [unit/s]; no floor."""
    return 1.0 + RBFBasis(speed_weights.size, alpha_x).design(x) @ speed_weights


def floored_speed(sdot: FloatArray) -> tuple[FloatArray, float]:
    """Speeds with the reproduction floor applied, and the floor value.

    Parameters
    ----------
    sdot : ndarray, shape (K,)
        Fitted speeds on a fine grid covering ``[0, L]``.

    Returns
    -------
    ndarray, shape (K,)
        ``max(sdot, floor)`` with ``floor = SPEED_FLOOR_FRACTION * max(sdot)``.
    float
        The floor [unit/s].
    """
    peak = float(sdot.max())
    if not peak > 0.0:
        raise SkillsError(f"Expected a speed profile sdot(x) that is positive somewhere on the "
                          f"path, got a peak of {peak:.3g}; check or replace the speed weights")
    floor = SPEED_FLOOR_FRACTION * peak
    return np.maximum(sdot, floor), floor


def time_from_arc(u: FloatArray, sdot: FloatArray, length: float) -> FloatArray:
    """Time ``t(u) = L int_0^u du' / sdot`` [s] on a grid of normalised arc length (K,).

    Cumulative Simpson quadrature (:func:`scipy.integrate.cumulative_simpson`): O(h^4) where
    ``sdot`` is smooth, against O(h^2) for the trapezoidal rule (measured on 4001 points:
    position error 4e-8 L instead of 3.5e-5 L against an adaptive ODE solution).
    """
    t = np.empty_like(u)
    t[0] = 0.0
    t[1:] = cumulative_simpson(length / sdot, x=u)
    return t


def hermite(xg: FloatArray, f: FloatArray, m: FloatArray, q: FloatArray) -> FloatArray:
    """Piecewise cubic Hermite interpolation.

    Parameters
    ----------
    xg : ndarray, shape (G,)
        Strictly increasing nodes.
    f, m : ndarray, shape (G,) or (G, d)
        Values and derivatives ``df/dx`` at the nodes.
    q : ndarray, shape (Q,)
        Query points in ``[xg[0], xg[-1]]``.

    Returns
    -------
    ndarray, shape (Q,) or (Q, d)
    """
    i = np.clip(np.searchsorted(xg, q, side="right") - 1, 0, xg.size - 2)
    h = xg[i + 1] - xg[i]
    r = (q - xg[i]) / h
    r2 = r * r
    r3 = r2 * r
    h00 = 2 * r3 - 3 * r2 + 1
    h10 = (r3 - 2 * r2 + r) * h
    h01 = -2 * r3 + 3 * r2
    h11 = (r3 - r2) * h
    if f.ndim == 2:
        h00, h10, h01, h11 = (c[:, None] for c in (h00, h10, h01, h11))
    out: FloatArray = h00 * f[i] + h10 * m[i] + h01 * f[i + 1] + h11 * m[i + 1]
    return out
