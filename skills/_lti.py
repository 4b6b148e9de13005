"""Exact discrete-time integration of the DMP transformation system.

The linear part of (A.38)-(A.39), written in normalised time ``u = t / tau`` (or normalised
arc length ``u = s / L`` for (3.30)-(3.31)), is the LTI system

    d/du [y, z] = A [y, z] + B w(u),    A = [[0, 1], [-az bz, -az]],   B = [0, 1],

driven by ``w = az bz g + F(x(u))``. With ``w`` linear between samples (first-order hold)
the step ``u -> u + h`` is exact:

    X[k+1] = Phi X[k] + G0 w[k] + G1 w[k+1].

Because the phase is a known function of ``u``, an open-loop roll-out is a linear filter of
the sampled input, run by :func:`scipy.signal.lfilter` in C. There is no phase lead: sample
``k`` is the state at ``u = k h`` exactly. The same matrices drive the one-step control loop.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import expm

FloatArray = NDArray[np.float64]


@lru_cache(maxsize=256)
def discretise(alpha_z: float, beta_z: float, h: float
               ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Transition matrices of one exact step of normalised length ``h``.

    Returns
    -------
    phi : ndarray, shape (2, 2)
    g0, g1 : ndarray, shape (2,)
        Input gains of ``w[k]`` and ``w[k+1]`` (first-order hold).
    """
    e = np.zeros((4, 4))
    e[0, 1] = 1.0
    e[1, 0] = -alpha_z * beta_z
    e[1, 1] = -alpha_z
    e[1, 2] = 1.0
    e[2, 3] = 1.0
    m = expm(e * h)
    phi = m[:2, :2].copy()
    p = m[:2, 2]
    r = m[:2, 3]
    g1 = r / h
    g0 = p - g1
    for a in (phi, g0, g1):
        a.setflags(write=False)
    return phi, g0, g1


def _filter_coefficients(phi: FloatArray, g0: FloatArray, g1: FloatArray, row: int
                         ) -> tuple[FloatArray, FloatArray]:
    """Numerator and denominator of the filter from ``w`` to component ``row`` of X.

    By Cayley-Hamilton, ``X[k+2] - a1 X[k+1] + a2 X[k] = G1 w[k+2] + (Phi G1 + G0 - a1 G1)
    w[k+1] + (Phi G0 - a1 G0) w[k]`` with ``a1 = tr Phi`` and ``a2 = det Phi``.
    """
    a1 = float(np.trace(phi))
    a2 = float(np.linalg.det(phi))
    b = np.array([g1[row], (phi @ g1 + g0 - a1 * g1)[row], (phi @ g0 - a1 * g0)[row]])
    a = np.array([1.0, -a1, a2])
    return b, a


def integrate(w: FloatArray, y0: FloatArray, z0: FloatArray, alpha_z: float, beta_z: float,
              h: float) -> tuple[FloatArray, FloatArray]:
    """Integrate the transformation system over ``K`` uniform steps of size ``h``.

    Parameters
    ----------
    w : ndarray, shape (K, d)
        Input ``az bz g + F`` at ``u = 0, h, ..., (K - 1) h``.
    y0, z0 : ndarray, shape (d,)
        State at ``u = 0``: position and scaled velocity ``z = tau dy/dt``.
    alpha_z, beta_z : float
        Gains of (A.38).
    h : float
        Step in normalised time, ``dt / tau``.

    Returns
    -------
    y, z : ndarray, shape (K, d)
        Exact solution at the sample points (for piecewise-linear ``w``).
    """
    # Imported here: scipy.signal costs about 0.5 s at import, which every `cell` start would pay.
    from scipy.signal import lfilter

    n = w.shape[0]
    y = np.empty_like(w)
    z = np.empty_like(w)
    y[0], z[0] = y0, z0
    if n == 1:
        return y, z
    phi, g0, g1 = discretise(float(alpha_z), float(beta_z), float(h))
    x1 = phi @ np.vstack([y0, z0]) + np.outer(g0, w[0]) + np.outer(g1, w[1])
    y[1], z[1] = x1[0], x1[1]
    if n == 2:
        return y, z
    for row, out in ((0, y), (1, z)):
        b, a = _filter_coefficients(phi, g0, g1, row)
        # Direct-form-II-transposed state after samples 0 and 1 (what lfiltic computes),
        # vectorised over the d columns.
        zi = np.empty((2, w.shape[1]))
        zi[0] = b[1] * w[1] + b[2] * w[0] - a[1] * out[1] - a[2] * out[0]
        zi[1] = b[2] * w[1] - a[2] * out[1]
        out[2:] = lfilter(b, a, w[2:], axis=0, zi=zi)[0]
    return y, z
