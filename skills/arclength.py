"""Arc length of sampled trajectories and arc-length derivatives (3.3.1-3.3.2).

A trajectory ``y(t)`` sampled at (possibly non-uniform) time stamps is re-parametrised by its
arc length ``s(t) = int_0^t ||ydot|| du`` (3.26). The speeds ``||ydot_k||`` (3.28) are estimated
by :func:`speeds_and_arc_length` and ``s_k`` is their cumulative trapezoidal quadrature, which
generalises (3.37)-(3.39) to non-uniform steps.

Speed estimate and measurement noise
    (3.40) differentiates the samples directly. On a recorded demonstration that multiplies
    the sensor noise by ``1 / dt``: 0.1 mm of white noise at 1 kHz adds speeds of about
    0.14 m/s, which inflates the arc length of a 0.3 m stroke by 56 % and makes the speed
    dip below any pause threshold many times. The field low-passes before it differentiates;
    here the velocity is the first derivative of a Savitzky-Golay fit
    (:func:`scipy.signal.savgol_filter`, ``deriv=1``): a cubic least-squares polynomial over a
    sliding window of :data:`SMOOTHING_WINDOW` seconds (0.1 s, ``polyorder``
    :data:`SMOOTHING_ORDER` = 3), zero phase, with polynomial fits over the first and last
    window at the ends; :func:`smoothed_positions` is the same fit's value. Chosen by
    measurement (``bench/bench_demos.py``: 0.3 m handwriting-like stroke, 4 s at 1 kHz,
    0.1 mm noise): arc-length error of the estimate 0.31 % with a 0.05 s window, 0.057 % with
    0.1 s, 0.030 % with 0.15 s; the 0.1 s window keeps the fitted path within 0.07 mm (0.03 mm
    of it the 50-kernel model error) and passes human motion (below about 10 Hz).
    The filter is applied only where there is measurable noise: :func:`noise_level` (from the
    fourth differences) above :data:`NOISE_FLOOR` of the demonstrated range. Noise-free data
    (simulated or synthetic) are thus differentiated exactly as before and keep their
    accuracy; real recordings are filtered.
    The filter needs a constant sample rate, as recorders deliver it; it is applied when the
    time steps agree to :data:`UNIFORM_STEP_TOLERANCE` (1 %) and the window holds at least
    :data:`MIN_SMOOTHING_SAMPLES` samples, otherwise (non-uniform stamps, or sparse samples
    such as a 50 Hz recording) the speeds come from second-order non-uniform differences
    (``np.gradient``, ``edge_order=2``; (3.40) is their first-order forward variant), as
    before. ``smoothing=None`` turns the filter off.

Arc-length derivatives ``y'(s_k)``, ``y''(s_k)`` follow the stable step rule under (3.41):
only neighbours at least ``delta`` away in arc length are used, so samples crowded together at
low speed (the start and end of a point-to-point movement) do not make the quotients unstable.
See :func:`arc_derivatives` for the stencils.

Where a demonstration stops (it is then not a regular curve, 3.3.1) is decided in
:mod:`skills.pauses` from these speeds.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import ShapeError, SkillsError, TimeError
from .validation import check_array, check_positive, check_trajectory, check_vector

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

#: Savitzky-Golay window of the speed estimate [s] (see the module docstring).
SMOOTHING_WINDOW = 0.1
#: Polynomial order of the Savitzky-Golay fit.
SMOOTHING_ORDER = 3
#: Fewest samples in a window for the filter to be applied (else plain differences).
MIN_SMOOTHING_SAMPLES = 7
#: Largest relative spread of the time steps, ``max |dt - median| / median``, for the filter.
UNIFORM_STEP_TOLERANCE = 0.01
#: Noise (:func:`noise_level`) below this fraction of the demonstrated range is no noise.
NOISE_FLOOR = 1e-5


def noise_level(y: FloatArray) -> float:
    """Robust estimate of white measurement noise [units of y] in samples ``y`` (K, d).

    The median absolute fourth difference over all coordinates, scaled to the standard
    deviation of white noise (``Delta^4`` of white noise has standard deviation
    ``sqrt(70) sigma``; MAD / 0.6745 estimates a normal standard deviation). The fourth
    differences of a smooth motion, about ``y^(4) dt^4``, are far smaller, so this reads the
    noise and not the motion. 0 for fewer than 5 samples.
    """
    if y.shape[0] < 5:
        return 0.0
    d4 = np.diff(y, n=4, axis=0)
    return float(np.median(np.abs(d4))) / (0.6745 * np.sqrt(70.0))


def smoothing_samples(t: FloatArray, y: FloatArray, smoothing: float | None) -> int:
    """Odd window length (samples) of the Savitzky-Golay filter for samples ``t`` (K,),
    ``y`` (K, d), or 0 when it does not apply: off, non-uniform steps, fewer than
    :data:`MIN_SMOOTHING_SAMPLES` in a window, or no measurable noise (below
    :data:`NOISE_FLOOR` of the demonstrated range, :func:`noise_level`). Trusted input."""
    if smoothing is None or t.size < MIN_SMOOTHING_SAMPLES:
        return 0
    dt = np.diff(t)
    step = float(np.median(dt))
    if not step > 0.0 or float(np.max(np.abs(dt - step))) > UNIFORM_STEP_TOLERANCE * step:
        return 0
    n = int(round(smoothing / step)) | 1
    n = min(n, t.size if t.size % 2 else t.size - 1)
    if n < MIN_SMOOTHING_SAMPLES:
        return 0
    span = float(np.max(np.ptp(y, axis=0)))
    return n if noise_level(y) > NOISE_FLOOR * span else 0


def smoothing_noise_gain(n: int) -> float:
    """Standard deviation of white noise after the Savitzky-Golay smoothing of ``n`` samples,
    relative to before (the root of the sum of the squared central coefficients)."""
    from scipy.signal import savgol_coeffs

    return float(np.sqrt(np.sum(savgol_coeffs(n, SMOOTHING_ORDER) ** 2)))


def velocities(t: FloatArray, y: FloatArray, smoothing: float | None = SMOOTHING_WINDOW
               ) -> FloatArray:
    """Velocity estimate ``ydot_k`` (K, d) of the samples; inputs are trusted.

    Savitzky-Golay derivative when it applies (:func:`smoothing_samples`), else second-order
    non-uniform differences (first order if K = 2). See the module docstring.
    """
    n = smoothing_samples(t, y, smoothing)
    if n:
        from scipy.signal import savgol_filter  # scipy.signal costs ~0.5 s at import

        step = float(t[-1] - t[0]) / (t.size - 1)
        return np.asarray(savgol_filter(y, n, SMOOTHING_ORDER, deriv=1, delta=step, axis=0,
                                        mode="interp"), dtype=np.float64)
    return np.gradient(y, t, axis=0, edge_order=2 if t.size >= 3 else 1)


def smoothed_positions(t: FloatArray, y: FloatArray, smoothing: float | None = SMOOTHING_WINDOW
                       ) -> FloatArray:
    """Positions (K, d) low-passed by the same Savitzky-Golay fit as :func:`velocities`, with
    the first and last sample kept exact (they are the start and the goal); ``y`` itself when
    the filter does not apply. Trusted input."""
    n = smoothing_samples(t, y, smoothing)
    if not n:
        return y
    from scipy.signal import savgol_filter

    out = np.asarray(savgol_filter(y, n, SMOOTHING_ORDER, axis=0, mode="interp"),
                     dtype=np.float64)
    out[0], out[-1] = y[0], y[-1]
    return out


def speeds_and_arc_length(t: FloatArray, y: FloatArray,
                          smoothing: float | None = SMOOTHING_WINDOW
                          ) -> tuple[FloatArray, FloatArray]:
    """Speeds ``||ydot_k||`` (3.28) and arc lengths ``s_k`` (3.37); inputs are trusted.

    Parameters
    ----------
    t : ndarray, shape (K,)
        Strictly increasing time stamps [s], K >= 2.
    y : ndarray, shape (K, d)
        Positions.
    smoothing : float or None
        Savitzky-Golay window [s] of the velocity estimate; None: plain differences. See the
        module docstring for when the filter applies.

    Returns
    -------
    sdot : ndarray, shape (K,)
        Speeds [unit/s].
    s : ndarray, shape (K,)
        Arc length [unit], ``s[0] = 0``, non-decreasing; ``s[-1]`` is ``L`` of (3.39).
    """
    sdot = np.linalg.norm(velocities(t, y, smoothing), axis=1)
    s = np.empty_like(sdot)
    s[0] = 0.0
    np.cumsum(0.5 * (sdot[1:] + sdot[:-1]) * np.diff(t), out=s[1:])
    return sdot, s


def arc_length_from_trajectory(t: ArrayLike, y: ArrayLike,
                               smoothing: float | None = SMOOTHING_WINDOW) -> FloatArray:
    """Arc length ``s_k`` at every sample by the trapezoidal rule (3.37)-(3.39).

    Parameters
    ----------
    t : array-like, shape (K,)
        Strictly increasing time stamps [s]; non-uniform steps are allowed.
    y : array-like, shape (K, d) or (K,)
        Positions.
    smoothing : float or None
        Savitzky-Golay window [s] of the speed estimate (module docstring); None: off.

    Returns
    -------
    ndarray, shape (K,)
        ``s[0] = 0``; ``s[-1]`` is the path length ``L`` (3.39), in the units of ``y``.
    """
    t_arr, y_arr = check_trajectory(t, y, min_samples=2)
    return speeds_and_arc_length(t_arr, y_arr, check_smoothing(smoothing))[1]


def check_smoothing(smoothing: float | None) -> float | None:
    """``smoothing`` as a positive float or None, else :class:`SkillsError`."""
    return None if smoothing is None else check_positive(smoothing, "smoothing")


def _stencil_weights(s: FloatArray, a: IntArray, b: IntArray, c: IntArray, k: IntArray
                     ) -> tuple[FloatArray, ...]:
    """Weights of the quadratic through samples ``a, b, c`` for ``y'`` and ``y''`` at ``s[k]``."""
    sa, sb, sc, se = s[a], s[b], s[c], s[k]
    da = (sa - sb) * (sa - sc)
    db = (sb - sa) * (sb - sc)
    dc = (sc - sa) * (sc - sb)
    d1 = ((2 * se - sb - sc) / da, (2 * se - sa - sc) / db, (2 * se - sa - sb) / dc)
    d2 = (2.0 / da, 2.0 / db, 2.0 / dc)
    return d1 + d2


def arc_derivatives_unchecked(s: FloatArray, y: FloatArray, delta: float
                              ) -> tuple[FloatArray, FloatArray]:
    """:func:`arc_derivatives` without validation (for trusted inner use)."""
    n = s.size
    k = np.arange(n)
    # First sample at least delta ahead / last sample at least delta behind (3.41 step rule).
    fwd = np.searchsorted(s, s + delta, side="left")
    bwd = np.searchsorted(s, s - delta, side="right") - 1
    has_f = fwd < n
    has_b = bwd >= 0
    fwd_c = np.minimum(fwd, n - 1)
    bwd_c = np.maximum(bwd, 0)
    fwd2 = np.searchsorted(s, s[fwd_c] + delta, side="left")
    bwd2 = np.searchsorted(s, s[bwd_c] - delta, side="right") - 1
    central = has_f & has_b
    start = ~has_b & has_f & (fwd2 < n)
    end = ~has_f & has_b & (bwd2 >= 0)
    three = central | start | end
    a = np.where(central, bwd_c, np.where(start, k, np.maximum(bwd2, 0)))
    b = np.where(central, k, np.where(start, fwd_c, bwd_c))
    c = np.where(central, fwd_c, np.where(start, np.minimum(fwd2, n - 1), k))
    if not np.all(three):
        # Samples too sparse for a 3-point stencil of step delta: take a distinct dummy triple
        # so the weights stay finite, then overwrite these rows with the 2-point rule.
        a = np.where(three, a, 0)
        b = np.where(three, b, n // 2)
        c = np.where(three, c, n - 1)
    wa, wb, wc, va, vb, vc = _stencil_weights(s, a, b, c, k)
    yp = wa[:, None] * y[a] + wb[:, None] * y[b] + wc[:, None] * y[c]
    ypp = va[:, None] * y[a] + vb[:, None] * y[b] + vc[:, None] * y[c]
    if not np.all(three):
        rows = ~three
        other = np.where(has_f, fwd_c, bwd_c)[rows]
        yp[rows] = (y[other] - y[rows]) / (s[other] - s[rows])[:, None]
        ypp[rows] = 0.0
    return yp, ypp


def arc_derivatives(s: ArrayLike, y: ArrayLike, delta: float) -> tuple[FloatArray, FloatArray]:
    """First and second arc-length derivatives with the stable step rule of (3.41).

    For sample ``k`` the forward neighbour is the nearest sample ``j > k`` with
    ``s_j - s_k >= delta`` and the backward neighbour the nearest ``j < k`` with
    ``s_k - s_j >= delta`` (the thesis' smallest ``|i_k|`` with ``|s_{k+i_k} - s_k| >= delta``,
    searched on both sides with :func:`numpy.searchsorted`). The derivatives are those of the
    quadratic through three samples:

    * both neighbours exist: backward, ``k``, forward; the second-order non-uniform central
      formula for ``y'`` (first order for ``y''`` when the two steps differ);
    * near the start (no backward neighbour): ``k``, forward, and the sample at least
      ``delta`` beyond the forward one (one-sided, second order for ``y'``); symmetrically
      near the end. The thesis uses the first-order quotients (3.41) there; the quadratic
      removes their ``delta/2 |y''|`` bias in ``y'``, which the forcing term multiplies by
      ``alpha_z L``.
    * samples too sparse for either (only when ``delta`` exceeds about a quarter of the
      length): the two-point quotient (3.41) for ``y'`` and ``y'' = 0``.

    Parameters
    ----------
    s : array-like, shape (K,)
        Non-decreasing arc length of the samples, K >= 2, ``s[-1] > s[0]``.
    y : array-like, shape (K, d) or (K,)
        Positions at ``s``.
    delta : float
        Smallest arc-length step used in a quotient, in the units of ``s``; ``0 < delta``.

    Returns
    -------
    yp, ypp : ndarray, shape (K, d)
        ``dy/ds`` (unit tangent, ``||yp|| ~ 1``, (3.29)) and ``d^2y/ds^2``.
    """
    s_arr = check_vector(s, "s")
    y_arr = check_array(y, "y", 1 if np.ndim(y) == 1 else 2)
    if y_arr.ndim == 1:
        y_arr = y_arr[:, None]
    if y_arr.shape[0] != s_arr.size or s_arr.size < 2:
        raise ShapeError(f"Expected s (K,) and y (K, d) with the same K >= 2, got s of shape "
                         f"{s_arr.shape} and y of shape {y_arr.shape}")
    if np.any(np.diff(s_arr) < 0.0):
        raise TimeError("Expected non-decreasing arc length s; compute it with "
                        "arc_length_from_trajectory")
    d = check_positive(delta, "delta")
    if not s_arr[-1] - s_arr[0] >= d:
        raise SkillsError(f"Expected delta <= path length {s_arr[-1] - s_arr[0]:.6g}, got {d:.6g}; "
                          f"use a smaller arc step")
    return arc_derivatives_unchecked(s_arr - s_arr[0], y_arr, d)


def __getattr__(name: str) -> Any:
    """The pause functions moved to :mod:`skills.pauses`; still importable from here."""
    if name in ("find_pauses", "split_at_pauses", "remove_standstills", "PAUSE_SPEED_FRACTION",
                "PAUSE_END_FRACTION"):
        from . import pauses

        return getattr(pauses, name)
    raise AttributeError(f"module 'skills.arclength' has no attribute {name!r}")
