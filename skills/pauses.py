"""Where a demonstration stops, and what to do about it (3.3.1-3.3.2).

A trajectory with speed ``sdot > 0`` is a regular curve and can be parametrised by arc length
(3.3.1); "if this condition is not fulfilled, then the trajectory needs to be segmented into
constituent parts with nonzero speed, except possibly at the two end points". People stop,
hesitate and slow down while they guide a robot, so a recorded demonstration rarely is one.

One definition, used by every function here and by :meth:`skills.aldmp.ALDMP.fit`:

    A **pause** is a maximal run of consecutive samples whose speed ``sdot_k`` (the filtered
    estimate of :func:`skills.arclength.speeds_and_arc_length`, 3.28) is below
    ``speed_fraction`` times the peak speed, that lasts at least ``min_duration`` seconds and
    whose first and last samples both lie at least ``end_fraction * L`` in arc length from
    the ends of the path. The rests at the two ends are not pauses (3.3.1 allows them).

Three ways to deal with pauses (``pauses=`` of :meth:`ALDMP.fit`, :data:`PAUSE_OPTIONS`):

``"refuse"``
    :class:`~skills.errors.PauseError` naming the times (:func:`find_pauses`).
``"remove"``
    Cut the standstills out of the time law (:func:`remove_standstills`). The rests at both
    ends (the samples within :func:`rest_tolerance` -- three noise standard deviations -- of
    the first or the last position, compared low-passed) are dropped. Inside every pause,
    extended on both sides to where the speed reaches ``RETIME_MARGIN`` times the pause
    threshold, a sample is kept only once the demonstrator has moved at least ``v_min dt``
    (the distance of the low-passed positions from the last kept sample, and at least three
    standard deviations of the measured noise, so that noise alone does not count as
    motion), ``v_min`` being
    that raised threshold and ``dt`` the sample's own time step; it keeps that one step as
    its duration, and the time of the samples dropped in between is taken out. A standstill thus
    disappears, a slow stretch keeps its points at a spacing of ``v_min dt`` and is re-timed
    to at least ``v_min``, and a uniformly sampled demonstration stays uniformly sampled (so
    the noise filter still applies). Removal repeats until no pause is left (at most
    :data:`MAX_REMOVAL_PASSES` passes, each on the speeds of the previous result), so **what
    removal returns, the fit accepts** with the same definition -- except a reversal of
    direction (a cusp; the directions over 2 % of the path before and after the pause more
    than 120 degrees apart): its speed is zero whatever the timing, it is not a standstill,
    it is left as it is and stays a pause (split there).
``"split"``
    Cut the demonstration at its pauses into regular segments (:func:`split_at_pauses`),
    one primitive each (:meth:`ALDMP.fit_segments`).
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .arclength import (
    SMOOTHING_WINDOW,
    check_smoothing,
    noise_level,
    smoothed_positions,
    smoothing_noise_gain,
    smoothing_samples,
    speeds_and_arc_length,
)
from .errors import SkillsError
from .validation import check_option, check_positive, check_trajectory

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]
PauseOption = Literal["remove", "refuse", "split"]
#: Valid ``pauses=`` options of the fits.
PAUSE_OPTIONS: tuple[str, ...] = ("remove", "refuse", "split")

#: A pause is a run of samples slower than this fraction of the peak speed ...
PAUSE_SPEED_FRACTION = 0.02
#: ... that starts and ends at least this fraction of the path length away from either end.
PAUSE_END_FRACTION = 0.02
#: Removal raises the speed of what it keeps to this multiple of the pause threshold.
RETIME_MARGIN = 2.0
#: A sample within this many noise standard deviations of an end's position rests there.
REST_NOISE_FACTOR = 3.0
#: Without measurable noise, a sample rests at an end within this fraction of the range.
REST_FLOOR = 1e-9
#: Arc length (fraction of L) over which the directions around a pause are compared ...
REVERSAL_ARC = 0.02
#: ... and the cosine below which the motion reverses there (more than 120 degrees).
REVERSAL_COSINE = -0.5
#: Most passes of :func:`remove_standstills` (one is enough but for filter edge effects).
MAX_REMOVAL_PASSES = 8


def check_pause_option(pauses: str) -> PauseOption:
    """``pauses`` if it is one of :data:`PAUSE_OPTIONS`, else :class:`UnknownOptionError`."""
    return check_option(pauses, "pauses", PAUSE_OPTIONS)  # type: ignore[return-value]


def check_pause_definition(speed_fraction: float, min_duration: float, end_fraction: float
                           ) -> tuple[float, float, float]:
    """Validated ``(speed_fraction, min_duration, end_fraction)`` of the pause definition."""
    f = check_positive(speed_fraction, "speed_fraction")
    e = check_positive(end_fraction, "end_fraction")
    m = float(min_duration)
    if not (f < 1.0 and e < 0.5 and np.isfinite(m) and m >= 0.0):
        raise SkillsError(f"Expected 0 < speed_fraction < 1, 0 < end_fraction < 0.5 and "
                          f"min_duration >= 0, got {speed_fraction!r}, {end_fraction!r} and "
                          f"{min_duration!r}")
    return f, m, e


def pause_index_ranges(t: FloatArray, sdot: FloatArray, s: FloatArray, speed_fraction: float,
                       min_duration: float, end_fraction: float) -> list[tuple[int, int]]:
    """Index ranges ``[k0, k1]`` (inclusive) of the pauses (module docstring); trusted input."""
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


def describe_pauses(t: FloatArray, runs: list[tuple[int, int]]) -> str:
    """``"t = 1.2 s to 1.5 s, t = 2 s"`` for pause index ranges ``runs``."""
    return ", ".join(f"t = {t[a]:.4g} s" + ("" if a == b else f" to {t[b]:.4g} s")
                     for a, b in runs)


def find_pauses(t: ArrayLike, y: ArrayLike, *, speed_fraction: float = PAUSE_SPEED_FRACTION,
                min_duration: float = 0.0, end_fraction: float = PAUSE_END_FRACTION,
                smoothing: float | None = SMOOTHING_WINDOW) -> list[tuple[float, float]]:
    """Interior pauses of a demonstration: where it is not a regular curve (3.3.1).

    See the module docstring for the definition. A reversal of direction (a cusp) slows to
    zero for an instant and counts as a pause with the default ``min_duration = 0``.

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
    smoothing : float or None
        Savitzky-Golay window [s] of the speed estimate
        (:func:`skills.arclength.speeds_and_arc_length`); None: unfiltered differences.

    Returns
    -------
    list of (float, float)
        ``(t_begin, t_end)`` [s] of each pause, in time order (equal for a one-sample pause).
    """
    t_arr, y_arr = check_trajectory(t, y, min_samples=2)
    f, m, e = check_pause_definition(speed_fraction, min_duration, end_fraction)
    sdot, s = speeds_and_arc_length(t_arr, y_arr, check_smoothing(smoothing))
    return [(float(t_arr[k0]), float(t_arr[k1]))
            for k0, k1 in pause_index_ranges(t_arr, sdot, s, f, m, e)]


def split_at_pauses(t: ArrayLike, y: ArrayLike, *,
                    speed_fraction: float = PAUSE_SPEED_FRACTION, min_duration: float = 0.0,
                    end_fraction: float = PAUSE_END_FRACTION,
                    smoothing: float | None = SMOOTHING_WINDOW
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
    speed_fraction, min_duration, end_fraction, smoothing
        Definition of a pause, see :func:`find_pauses`.

    Returns
    -------
    list of (ndarray (K_i,), ndarray (K_i, d))
        Time stamps (the original ones, not shifted to 0) and positions of each segment.
    """
    t_arr, y_arr = check_trajectory(t, y, min_samples=2)
    f, m, e = check_pause_definition(speed_fraction, min_duration, end_fraction)
    return split_unchecked(t_arr, y_arr, f, m, e, check_smoothing(smoothing))


def split_unchecked(t: FloatArray, y: FloatArray, speed_fraction: float, min_duration: float,
                    end_fraction: float, smoothing: float | None
                    ) -> list[tuple[FloatArray, FloatArray]]:
    """:func:`split_at_pauses` on trusted input."""
    out: list[tuple[FloatArray, FloatArray]] = []
    todo = [(t, y)]
    while todo:
        ts, ys = todo.pop()
        if ts.size < 2:
            continue
        sdot, s = speeds_and_arc_length(ts, ys, smoothing)
        if s[-1] <= 0.0:
            continue
        runs = pause_index_ranges(ts, sdot, s, speed_fraction, min_duration, end_fraction)
        if not runs:
            out.append((ts, ys))
            continue
        bounds = [0] + [k for run in runs for k in run] + [ts.size - 1]
        pieces = [(ts[a:b + 1], ys[a:b + 1]) for a, b in zip(bounds[::2], bounds[1::2],
                                                                strict=True)]
        todo.extend(reversed(pieces))
    out.sort(key=lambda seg: float(seg[0][0]))
    return out


def _slow_regions(sdot: FloatArray, runs: list[tuple[int, int]], v_min: float
                  ) -> list[tuple[int, int]]:
    """Index ranges to thin: each pause run grown while ``sdot < v_min``; merged, in order."""
    n = sdot.size
    merged: list[tuple[int, int]] = []
    for a, b in runs:
        while a > 1 and sdot[a - 1] < v_min:
            a -= 1
        while b < n - 2 and sdot[b + 1] < v_min:
            b += 1
        if merged and a <= merged[-1][1] + 1:
            merged[-1] = (merged[-1][0], max(b, merged[-1][1]))
        else:
            merged.append((a, b))
    return merged


def _reverses(ys: FloatArray, s: FloatArray, run: tuple[int, int]) -> bool:
    """Whether the motion leaves pause ``run`` against the way it came: the directions over
    :data:`REVERSAL_ARC` of the path before and after it are more than 120 degrees apart
    (their cosine is below :data:`REVERSAL_COSINE`); trusted input."""
    a, b = run
    step = REVERSAL_ARC * float(s[-1])
    i = int(np.searchsorted(s, s[a] - step, side="right")) - 1
    j = int(np.searchsorted(s, s[b] + step, side="left"))
    d_in = ys[a] - ys[max(i, 0)]
    d_out = ys[min(j, s.size - 1)] - ys[b]
    norm = float(np.linalg.norm(d_in) * np.linalg.norm(d_out))
    return norm > 0.0 and float(d_in @ d_out) < REVERSAL_COSINE * norm


def _end_rests(t: FloatArray, y: FloatArray, smoothing: float | None) -> tuple[int, int]:
    """``(a, b)``: samples ``1..a-1`` rest at the start and ``b+1..K-2`` at the end, i.e. they
    lie within :func:`rest_tolerance` of the first (last) sample; trusted input."""
    ys = smoothed_positions(t, y, smoothing)
    tol = rest_tolerance(t, y, smoothing)
    moved0 = np.flatnonzero(np.linalg.norm(ys - ys[0], axis=1) > tol)
    moved1 = np.flatnonzero(np.linalg.norm(ys - ys[-1], axis=1) > tol)
    if not moved0.size or not moved1.size:          # it never moves: nothing is a rest
        return 1, t.size - 2
    return int(moved0[0]), max(int(moved1[-1]), int(moved0[0]))


def rest_tolerance(t: FloatArray, y: FloatArray, smoothing: float | None) -> float:
    """Distance [units of y] within which a low-passed sample counts as at rest at the
    position of another: :data:`REST_NOISE_FACTOR` times the noise left after the filter
    (:func:`skills.arclength.noise_level` times the filter's noise gain) where it applies
    (:func:`skills.arclength.smoothing_samples`), at least :data:`REST_FLOOR` of the
    demonstrated range (numerically the same position, as a hold repeats it); trusted."""
    span = float(np.max(np.ptp(y, axis=0)))
    n = smoothing_samples(t, y, smoothing)
    sigma = noise_level(y) * smoothing_noise_gain(n) if n else 0.0
    return max(REST_NOISE_FACTOR * sigma, REST_FLOOR * span)


def _thin(t: FloatArray, ys: FloatArray, regions: list[tuple[int, int]], v_min: float,
          tol: float) -> NDArray[np.bool_]:
    """Keep mask of one removal pass over ``regions``: a sample is kept once the (low-passed)
    position ``ys`` has moved ``max(v_min dt, tol)`` away from the last kept one; trusted."""
    dt = np.diff(t)
    keep = np.ones(t.size, dtype=bool)
    for a, b in regions:
        last = a - 1
        for j in range(max(a, 1), b + 1):
            if float(np.linalg.norm(ys[j] - ys[last])) >= max(v_min * dt[j - 1], tol):
                last = j
            else:
                keep[j] = False
    keep[0] = keep[-1] = True
    return keep


def _times(t: FloatArray, keep: NDArray[np.bool_], min_step: float = 0.0) -> FloatArray:
    """New time stamps (from ``t[0]``) of the kept samples: each keeps its own step, but at
    least ``min_step`` (half the sampling period: a recorder that closes with a sample 1 ns
    after the last one would otherwise give the motion up to a kept sample an infinite
    speed)."""
    steps = np.diff(t)[keep[1:]]
    if keep.all() and not np.any(steps < min_step):
        return t.copy()                              # nothing cut: the time stamps as they are
    return t[0] + np.concatenate([[0.0], np.cumsum(np.maximum(steps, min_step))])


def removal_unchecked(t: FloatArray, y: FloatArray, speed_fraction: float, min_duration: float,
                      end_fraction: float, smoothing: float | None
                      ) -> tuple[IntArray, FloatArray]:
    """Indices of the kept samples and their new time stamps (from ``t[0]``) after removing
    the standstills (module docstring); trusted input."""
    keep = np.ones(t.size, dtype=bool)
    scale = float(np.abs(y).max()) if y.size else 0.0
    if not float(np.max(np.ptp(y, axis=0))) > REST_FLOOR * scale:
        return np.arange(t.size), t.copy()           # it never moves: nothing to cut
    if t.size >= 3:
        first, last = _end_rests(t, y, smoothing)
        keep[1:first] = False
        keep[last + 1:-1] = False
    idx = np.flatnonzero(keep)
    step = 0.5 * float(np.median(np.diff(t)))      # half the sampling period
    tt, yy = _times(t, keep, step), y[keep]
    for p in range(MAX_REMOVAL_PASSES):
        if tt.size < 3:
            break
        sdot, s = speeds_and_arc_length(tt, yy, smoothing)
        runs = pause_index_ranges(tt, sdot, s, speed_fraction, min_duration, end_fraction)
        if not runs:
            break
        ys = smoothed_positions(tt, yy, smoothing)
        runs = [r for r in runs if not _reverses(ys, s, r)]
        if not runs:
            break
        v_min = RETIME_MARGIN * speed_fraction * float(sdot.max())
        kept = _thin(tt, ys, _slow_regions(sdot, runs, v_min), v_min,
                     REST_NOISE_FACTOR * noise_level(yy) if smoothing_samples(
                         tt, yy, smoothing) else 0.0)
        if kept.all() or p > 0:
            # what is still slow after a pass (the filter's response at a seam, a sharp turn
            # whose samples all moved far enough): drop the slow samples themselves
            for a, b in runs:
                kept[a:b + 1] = False
            kept[0] = kept[-1] = True
        idx, tt, yy = idx[kept], _times(tt, kept, step), yy[kept]
    kept = _moved(yy, REST_FLOOR * scale)
    return idx[kept], _times(tt, kept, step)


def _moved(y: FloatArray, tiny: float) -> NDArray[np.bool_]:
    """Keep mask that drops every sample at the position of the last kept one (within
    ``tiny``): a repeated position is not a point the demonstrator moved by, and it would put
    a zero-length step into the arc length (3.28). The last sample stays (the goal), in place of
    a kept one at its position; trusted input."""
    keep = np.ones(len(y), dtype=bool)
    last = 0
    for j in range(1, len(y)):
        if float(np.linalg.norm(y[j] - y[last])) > tiny:
            last = j
        else:
            keep[j] = False
    if not keep[-1]:
        keep[last] = last == 0
        keep[-1] = True
    return keep


def remove_standstills(t: ArrayLike, y: ArrayLike, *,
                       speed_fraction: float = PAUSE_SPEED_FRACTION, min_duration: float = 0.0,
                       end_fraction: float = PAUSE_END_FRACTION,
                       smoothing: float | None = SMOOTHING_WINDOW
                       ) -> tuple[FloatArray, FloatArray, float]:
    """Cut the standstills out of a demonstration's time law, keeping the points it moved by.

    See the module docstring (``"remove"``). With the same pause parameters,
    :meth:`skills.aldmp.ALDMP.fit` accepts the result unless the demonstration reverses its
    direction somewhere (a cusp, which is no standstill: split it there). The first and the
    last sample are always kept, so the start and the goal stay exact. A second call removes
    nothing more than the rests' filter edges.

    Parameters
    ----------
    t : array-like, shape (K,)
        Strictly increasing time stamps [s], K >= 2.
    y : array-like, shape (K, d) or (K,)
        Positions (joints [rad or m], or any coordinates).
    speed_fraction, min_duration, end_fraction, smoothing
        Definition of a pause, see :func:`find_pauses`.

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
    idx, new_t = standstill_removal(t_arr, y_arr, speed_fraction=speed_fraction,
                                    min_duration=min_duration, end_fraction=end_fraction,
                                    smoothing=smoothing)
    y_out = y_arr[idx]
    new_t = new_t - new_t[0]
    removed = max(float(t_arr[-1] - t_arr[0] - new_t[-1]), 0.0)
    return new_t, (y_out[:, 0] if np.ndim(y) == 1 else y_out), removed


def standstill_removal(t: ArrayLike, y: ArrayLike, *,
                       speed_fraction: float = PAUSE_SPEED_FRACTION, min_duration: float = 0.0,
                       end_fraction: float = PAUSE_END_FRACTION,
                       smoothing: float | None = SMOOTHING_WINDOW
                       ) -> tuple[IntArray, FloatArray]:
    """Which samples :func:`remove_standstills` keeps, and their new time stamps.

    For callers that cut other data along (the poses of a demonstration whose standstills
    were found on a derived signal, say). Parameters as :func:`remove_standstills`.

    Returns
    -------
    index : ndarray of int, shape (K',)
        Increasing indices of the kept samples; the first is 0, the last K - 1.
    t : ndarray, shape (K',)
        Their new, strictly increasing time stamps [s], starting at ``t[0]``.
    """
    t_arr, y_arr = check_trajectory(t, y, min_samples=2)
    f, m, e = check_pause_definition(speed_fraction, min_duration, end_fraction)
    return removal_unchecked(t_arr, y_arr, f, m, e, check_smoothing(smoothing))
