"""Arc length of sampled trajectories, arc-length derivatives and pause handling (3.3.1-3.3.2).

A trajectory ``y(t)`` sampled at (possibly non-uniform) time stamps is re-parametrised by its
arc length ``s(t) = int_0^t ||ydot|| du`` (3.26). The speeds ``||ydot_k||`` come from a
second-order finite difference on the non-uniform time stamps (``np.gradient`` with
``edge_order=2``; (3.40) is the first-order forward variant of the thesis) and ``s_k`` is their
cumulative trapezoidal quadrature, which generalises (3.37)-(3.39) to non-uniform steps.

Arc-length derivatives ``y'(s_k)``, ``y''(s_k)`` follow the stable step rule under (3.41):
only neighbours at least ``delta`` away in arc length are used, so samples crowded together at
low speed (the start and end of a point-to-point movement) do not make the quotients unstable.
See :func:`arc_derivatives` for the stencils.

A demonstration that stops in the middle is not a regular curve (3.3.1) and must be split;
:func:`find_pauses` and :func:`split_at_pauses` implement the definition of a pause used by
:meth:`skills.aldmp.ALDMP.fit`. A demonstration guided in presses (the arm at rest between
them) can instead have its standstills cut out in time: :func:`remove_standstills`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import ShapeError, SkillsError, TimeError
from .validation import check_array, check_positive, check_trajectory, check_vector

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

#: A pause is a run of samples slower than this fraction of the peak speed ...
PAUSE_SPEED_FRACTION = 0.02
#: ... that starts and ends at least this fraction of the path length away from either end.
PAUSE_END_FRACTION = 0.02


def speeds_and_arc_length(t: FloatArray, y: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Speeds ``||ydot_k||`` (3.28) and arc lengths ``s_k`` (3.37); inputs are trusted.

    Parameters
    ----------
    t : ndarray, shape (K,)
        Strictly increasing time stamps [s], K >= 2.
    y : ndarray, shape (K, d)
        Positions.

    Returns
    -------
    sdot : ndarray, shape (K,)
        Speeds [unit/s] from second-order non-uniform differences (first order if K = 2).
    s : ndarray, shape (K,)
        Arc length [unit], ``s[0] = 0``, non-decreasing; ``s[-1]`` is ``L`` of (3.39).
    """
    if t.size >= 3:
        yd = np.gradient(y, t, axis=0, edge_order=2)
    else:
        yd = np.gradient(y, t, axis=0, edge_order=1)
    sdot = np.linalg.norm(yd, axis=1)
    s = np.empty_like(sdot)
    s[0] = 0.0
    np.cumsum(0.5 * (sdot[1:] + sdot[:-1]) * np.diff(t), out=s[1:])
    return sdot, s


def arc_length_from_trajectory(t: ArrayLike, y: ArrayLike) -> FloatArray:
    """Arc length ``s_k`` at every sample by the trapezoidal rule (3.37)-(3.39).

    Parameters
    ----------
    t : array-like, shape (K,)
        Strictly increasing time stamps [s]; non-uniform steps are allowed.
    y : array-like, shape (K, d) or (K,)
        Positions.

    Returns
    -------
    ndarray, shape (K,)
        ``s[0] = 0``; ``s[-1]`` is the path length ``L`` (3.39), in the units of ``y``.
    """
    t_arr, y_arr = check_trajectory(t, y, min_samples=2)
    return speeds_and_arc_length(t_arr, y_arr)[1]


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


def pause_index_ranges(t: FloatArray, sdot: FloatArray, s: FloatArray, speed_fraction: float,
               min_duration: float, end_fraction: float) -> list[tuple[int, int]]:
    """Index ranges ``[k0, k1]`` (inclusive) of the pauses (:func:`find_pauses`); trusted input."""
    length = s[-1]
    peak = sdot.max()
    if length <= 0.0 or peak <= 0.0:
        return []
    slow = np.concatenate([[False], sdot < speed_fraction * peak, [False]])
    edges = np.flatnonzero(np.diff(slow.astype(np.int8)))
    runs = []
    for k0, k1 in zip(edges[::2], edges[1::2] - 1, strict=True):
        interior = s[k0] >= end_fraction * length and length - s[k1] >= end_fraction * length
        if interior and t[k1] - t[k0] >= min_duration:
            runs.append((int(k0), int(k1)))
    return runs


def _check_pause_options(speed_fraction: float, min_duration: float, end_fraction: float
                         ) -> tuple[float, float, float]:
    f = check_positive(speed_fraction, "speed_fraction")
    e = check_positive(end_fraction, "end_fraction")
    m = float(min_duration)
    if not (f < 1.0 and e < 0.5 and np.isfinite(m) and m >= 0.0):
        raise SkillsError(f"Expected 0 < speed_fraction < 1, 0 < end_fraction < 0.5 and "
                          f"min_duration >= 0, got {speed_fraction!r}, {end_fraction!r} and "
                          f"{min_duration!r}")
    return f, m, e


def find_pauses(t: ArrayLike, y: ArrayLike, *, speed_fraction: float = PAUSE_SPEED_FRACTION,
                min_duration: float = 0.0, end_fraction: float = PAUSE_END_FRACTION
                ) -> list[tuple[float, float]]:
    """Interior pauses of a demonstration: where it is not a regular curve (3.3.1).

    A pause is a maximal run of consecutive samples whose speed ``||ydot||`` (second-order
    differences) is below ``speed_fraction`` times the peak speed, that lasts at least
    ``min_duration`` seconds, and whose first and last samples both lie at least
    ``end_fraction * L`` in arc length away from the ends of the path. The last condition
    excludes the rest (and the sensor jitter in it) at the start and end of a point-to-point
    movement, which the arc-length representation handles. A reversal of direction (a cusp)
    slows to zero for an instant and counts as a pause with the default ``min_duration = 0``.

    Parameters
    ----------
    t : array-like, shape (K,)
        Strictly increasing time stamps [s].
    y : array-like, shape (K, d) or (K,)
        Positions.
    speed_fraction : float
        Speed threshold as a fraction of the peak speed, in (0, 1); default 0.02.
    min_duration : float
        Shortest run that counts, [s], >= 0; default 0 (a single slow sample counts).
    end_fraction : float
        Arc-length margin at both ends as a fraction of ``L``, in (0, 0.5); default 0.02.

    Returns
    -------
    list of (float, float)
        ``(t_begin, t_end)`` [s] of each pause, in time order (equal for a one-sample pause).
    """
    t_arr, y_arr = check_trajectory(t, y, min_samples=2)
    f, m, e = _check_pause_options(speed_fraction, min_duration, end_fraction)
    sdot, s = speeds_and_arc_length(t_arr, y_arr)
    return [(float(t_arr[k0]), float(t_arr[k1]))
            for k0, k1 in pause_index_ranges(t_arr, sdot, s, f, m, e)]


def split_at_pauses(t: ArrayLike, y: ArrayLike, *,
                    speed_fraction: float = PAUSE_SPEED_FRACTION, min_duration: float = 0.0,
                    end_fraction: float = PAUSE_END_FRACTION
                    ) -> list[tuple[FloatArray, FloatArray]]:
    """Split a demonstration at its pauses (:func:`find_pauses`) into regular segments.

    A pause over samples ``k0..k1`` ends the segment before it at sample ``k0`` and starts the
    one after it at ``k1`` (the stationary samples in between are dropped; a one-sample pause
    such as a cusp is shared by both). Segments are split again until none has a pause by its
    own peak speed, and segments of zero length are dropped, so each returned segment has no
    pause for :meth:`skills.aldmp.ALDMP.fit` with the same pause parameters. A segment may
    still be too short for a given number of basis functions.

    Parameters
    ----------
    t : array-like, shape (K,)
        Strictly increasing time stamps [s].
    y : array-like, shape (K, d) or (K,)
        Positions.
    speed_fraction, min_duration, end_fraction
        Definition of a pause, see :func:`find_pauses`.

    Returns
    -------
    list of (ndarray (K_i,), ndarray (K_i, d))
        Time stamps (the original ones, not shifted to 0) and positions of each segment.
    """
    t_arr, y_arr = check_trajectory(t, y, min_samples=2)
    f, m, e = _check_pause_options(speed_fraction, min_duration, end_fraction)
    out: list[tuple[FloatArray, FloatArray]] = []
    todo = [(t_arr, y_arr)]
    while todo:
        ts, ys = todo.pop()
        if ts.size < 2:
            continue
        sdot, s = speeds_and_arc_length(ts, ys)
        if s[-1] <= 0.0:
            continue
        runs = pause_index_ranges(ts, sdot, s, f, m, e)
        if not runs:
            out.append((ts, ys))
            continue
        bounds = [0] + [k for run in runs for k in run] + [ts.size - 1]
        pieces = [(ts[a:b + 1], ys[a:b + 1]) for a, b in zip(bounds[::2], bounds[1::2],
                                                                strict=True)]
        todo.extend(reversed(pieces))
    out.sort(key=lambda seg: float(seg[0][0]))
    return out


def remove_standstills(t: ArrayLike, y: ArrayLike, speed_fraction: float = PAUSE_SPEED_FRACTION
                       ) -> tuple[FloatArray, FloatArray, float]:
    """Cut the standstills out of a demonstration, keeping its course and its speeds.

    Guiding in presses (from the keyboard, or by hand with stops) leaves the arm at rest
    between the presses; such a demonstration is not a regular curve (3.3.1) and
    :meth:`skills.aldmp.ALDMP.fit` refuses it. Here every sample interval ``[t_{k-1}, t_k]``
    whose mean speed ``||y_k - y_{k-1}|| / (t_k - t_{k-1})`` is at most ``speed_fraction``
    times the peak speed is a standstill: its end sample ``k`` is dropped and its duration is
    taken out of every later time stamp. Samples that end a moving interval are all kept with
    their positions, and each keeps the duration of its own interval, so the motion keeps its
    speeds and loses only the waits (and the rest at either end). The first sample is always
    kept, and so is the last one unless it repeats the last kept position (a hold), so the
    start and the goal stay exact; after a final slow creep the goal follows the last kept
    sample by the duration of the last step.

    The threshold is the one of :func:`find_pauses` (the same ``speed_fraction`` of the peak
    speed, default :data:`PAUSE_SPEED_FRACTION`). What still differs from a pause of
    :func:`find_pauses`: speeds are the first-order mean speeds of the intervals (a standstill
    lies between two samples), not the second-order sample speeds ``||ydot_k||`` of
    :func:`speeds_and_arc_length` (3.28), and the peak is the peak of those interval speeds
    (the two peaks differ by the overshoot of the one-sided end stencils; the interval peak
    does not change when holds are removed, which makes the result a fixed point); the rest at
    the start and the end counts too (``end_fraction`` does not apply); there is no
    ``min_duration``; and a reversal of direction (a cusp) is not a standstill and stays.

    On a demonstration whose standstills are holds (the same position repeated) every interval
    left keeps its displacement and duration, hence its speed and the peak, so a second call
    removes nothing.

    Parameters
    ----------
    t : array-like, shape (K,)
        Strictly increasing time stamps [s], K >= 2.
    y : array-like, shape (K, d) or (K,)
        Positions (joints [rad or m], or any coordinates).
    speed_fraction : float
        Standstill threshold as a fraction of the peak speed, in (0, 1); default 0.02.

    Returns
    -------
    t : ndarray, shape (K',)
        Strictly increasing time stamps of the kept samples [s], starting at 0.
    y : ndarray, shape (K', d) or (K',)
        The kept samples (same number of dimensions as the input ``y``), in order.
    removed : float
        Seconds of standstill taken out, ``(t[-1] - t[0]) - t_out[-1]``.
    """
    t_arr, y_arr = check_trajectory(t, y, min_samples=2)
    f, _, _ = _check_pause_options(speed_fraction, 0.0, PAUSE_END_FRACTION)
    keep, new_t = standstill_mask(t_arr, y_arr, f)
    y_out = y_arr[keep]
    removed = float(t_arr[-1] - t_arr[0] - new_t[-1])
    return new_t, (y_out[:, 0] if np.ndim(y) == 1 else y_out), max(removed, 0.0)


def standstill_mask(t: FloatArray, y: FloatArray, speed_fraction: float
                    ) -> tuple[NDArray[np.bool_], FloatArray]:
    """Samples kept by :func:`remove_standstills` and their new times; trusted input.

    Returns
    -------
    keep : ndarray of bool, shape (K,)
        True for the first sample, for every sample that ends a moving interval and for the
        last sample unless it repeats the last kept position.
    new_t : ndarray, shape (keep.sum(),)
        Time stamps of the kept samples, starting at 0.
    """
    dt = np.diff(t)
    speed = np.linalg.norm(np.diff(y, axis=0), axis=1) / dt
    peak = float(speed.max())
    if not peak > 0.0:
        return np.ones(t.size, dtype=bool), t - t[0]
    moving = speed > speed_fraction * peak
    last = int(np.flatnonzero(np.concatenate([[True], moving]))[-1])
    if last < t.size - 1 and np.any(y[-1] != y[last]):
        moving[-1] = True              # a final creep: keep the goal, over the last step
    keep = np.concatenate([[True], moving])
    new_t = np.concatenate([[0.0], np.cumsum(np.where(moving, dt, 0.0))])[keep]
    return keep, new_t
