"""Arc-length dynamic movement primitive, AL-DMP (3.3.1-3.3.4).

The DMP (A.38)-(A.40) is written in arc length ``s`` with the time constant replaced by the
path length ``L`` (3.30)-(3.32):

    L z' = az (bz (g - y) - z) + F(x),    L y' = z,    L x' = -ax x,

so the forcing-term weights describe only the spatial course ``y(s)``; the timing is a
separate speed profile ``sdot(x)`` (3.48, :mod:`skills.speed_profile`). In normalised arc
length ``u = s / L`` this is the LTI system of :mod:`skills._lti` with ``tau -> L``.

Fit (3.34)-(3.51)
    Speeds and arc length by :func:`skills.arclength.speeds_and_arc_length` (second-order
    non-uniform differences, trapezoidal rule), derivatives ``y', y''`` by the stable step
    rule of (3.41) (:func:`skills.arclength.arc_derivatives`), targets (3.35)
    ``F = L^2 y'' - az (bz (g - y) - L y')``, phase (3.45), and weights by least squares
    (3.42)-(3.44). Deviation: each row is weighted by its trapezoidal arc-length quadrature
    weight (~ ``Delta s``), so the discrete fit approximates ``int (F - Psi w)^2 ds`` and does
    not depend on how the samples are spread along the path. Unweighted rows let the many
    slow samples at the ends of a point-to-point demonstration dominate, and the weights then
    change with the timing, which defeats the point of the representation (Fig. 3.6).
Speed profile (3.48)-(3.51)
    Deviation: the linear least-squares fit (3.49)-(3.51) is refined so that the reproduced
    time law matches the demonstration (``speed_fit="time"``, default;
    :func:`skills.speed_profile.speed_weights_from_samples`). ``speed_fit="thesis"`` keeps
    the linear fit; it finishes point-to-point reproductions 3.6 % (minimum jerk) to 6.4 %
    (the re-timing of Fig. 3.6) early, because a smooth 20-kernel profile cannot follow the
    ``s^(2/3)`` rise of the speed at the ends, where such movements spend much of their time.
Reproduction (3.3.3)
    By (3.60)-(3.62) every time derivative is the arc-length one times ``sdot``, so the path
    does not depend on ``sdot``. :meth:`ALDMP.rollout` integrates the path exactly in ``u``
    (:func:`skills._lti.integrate` on ``N_GRID`` points), integrates the time law
    ``t(s) = int ds / sdot`` by cumulative Simpson quadrature, inverts it onto the time grid
    ``k dt`` and interpolates ``y`` with cubic Hermite polynomials (``dy/du = z``). This is
    the exact solution of Algorithm 1's equations (4e-8 L from an adaptive ODE solver);
    :class:`ALDMPStepper` is Algorithm 1 itself (Euler, O(dt) from the roll-out).
    Speeds are floored at ``SPEED_FLOOR_FRACTION`` (1 %) of the peak fitted speed
    (:mod:`skills.speed_profile`), so a reproduction never stalls where the fitted ``sdot``
    of a point-to-point demonstration approaches or crosses zero; it stops when ``s`` reaches
    ``L`` (``x = exp(-ax)``), exactly at the end of the path. The fitted speed at ``x = 1``
    is a few percent of the peak, so a reproduction starts moving at that speed, not from
    rest; :meth:`ALDMP.to_dmp` therefore gives the DMP that start velocity
    (``DMP.start_velocity_``): the conversion reproduces the AL-DMP to 9e-5 relative RMSE
    (6.5e-4 from rest), 4e-6 of the range per DoF with 50 + 50 kernels (7 DoF,
    ``bench/bench_skills.py``).
Initial state
    The arc-length velocity is a unit tangent everywhere (3.29), also at ``s = 0`` where the
    time velocity is zero. The fit stores it as ``start_tangent_`` and the path starts from
    ``z0 = L start_tangent_``; starting from ``z0 = 0`` instead deviates from the demonstrated
    path by 0.4 % of ``L`` (RMS; 1.1 % max, near the start). The thesis leaves ``z0`` open.
Pauses and noise
    ``fit(pauses=...)``: a demonstration that stops inside is refused with
    :class:`~skills.errors.PauseError` ("refuse", the default; one definition of a pause for
    everything, :mod:`skills.pauses`), or has its standstills cut out of the time law first
    ("remove", :func:`skills.pauses.remove_standstills`: what it returns, the fit accepts),
    or is one primitive per regular segment (:meth:`ALDMP.fit_segments`; "split" refuses a
    demonstration with pauses and names the segments). Measurement noise is low-passed by
    the speed estimate (Savitzky-Golay, :mod:`skills.arclength`), and the forcing targets
    use the same low-passed positions (start and goal exact): with 0.1 mm of noise at 1 kHz
    the path stays within 0.06 mm and the length within 0.06 % (``bench/bench_demos.py``).

Measured (3-D test curve, 1001 samples, 20 + 20 kernels): re-timing by the nonlinear warp of
Fig. 3.6 changes the weights by 3e-5 (relative) and the path by 2e-6 L (RMS); 30 random
monotone warps on 300-2000 uniform or random time stamps: at most 8.5e-4 and 5.2e-5 L. Path
error against the true curve 4.6e-5 L; duration error <= 0.3 %; time-domain RMSE 3e-3 of
the range. Defaults: ``ARC_STEP_FRACTION`` (1 % of ``L``; 0.5-1 % were best, larger steps
bias, smaller ones amplify noise) and ``N_GRID`` = 4001 path points (path 2.5e-8 L from a
64001-point grid).
"""

from __future__ import annotations

import math
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _aldmp_core as core
from ._aldmp_core import aldmp_fit_parameters, aldmp_path, aldmp_rollout, aldmp_time_law
from ._aldmp_stepper import ALDMPStepper
from .arclength import (
    SMOOTHING_WINDOW,
    check_smoothing,
    smoothed_positions,
    speeds_and_arc_length,
)
from .dmp import AMPLITUDE_TOL, DMP, Scaling, check_gains, gain_params
from .errors import PauseError, ShapeError, SkillsError, TooFewSamplesError, ZeroLengthError
from .pauses import (
    PAUSE_END_FRACTION,
    PAUSE_SPEED_FRACTION,
    PauseOption,
    check_pause_definition,
    check_pause_option,
    describe_pauses,
    pause_index_ranges,
    removal_unchecked,
    split_unchecked,
)
from .speed_profile import SPEED_FITS, hermite, speed_from_phase
from .validation import (
    check_array,
    check_count,
    check_option,
    check_positive,
    check_trajectory,
    check_vector,
)

FloatArray = NDArray[np.float64]
SpeedFit = Literal["time", "thesis"]

#: A path shorter than this times the largest coordinate magnitude has zero length.
ZERO_LENGTH_TOL = 1e-9


class ALDMP:
    """Arc-length DMP (3.30)-(3.33) with a learned speed profile (3.48).

    Parameters
    ----------
    weights : array-like, shape (n_weights, n_dims)
        Forcing-term weights ``w_i`` in normalised arc length (3.42)-(3.44).
    speed_weights : array-like, shape (n_speed_weights,)
        Speed-profile weights ``v_i`` (3.48); all zero gives ``sdot = 1``.
    length : float
        Arc-length constant ``L`` (3.27) [units of y]; it replaces ``tau``.
    start, goal : array-like, shape (n_dims,)
        Initial position ``y0`` and attractor ``g``.
    start_tangent : array-like, shape (n_dims,), optional
        Arc-length velocity ``y'(0)`` (a unit vector after :meth:`fit`); the path starts from
        ``z0 = L start_tangent``. Default zeros (see the module docstring for the effect).
    duration : float, optional
        Demonstrated duration [s]; default: the duration of a reproduction.
    alpha_z, beta_z, alpha_x : float
        Gains of (3.30)-(3.32).
    scaling : {"none", "amplitude"}
        Amplitude factor ``S`` of the forcing term ``F = S sum w_i Psi_i x / sum Psi``:
        "amplitude" is ``diag(g - y0)`` of (A.41) and (3.36); "none" (default) is the identity.
        "none" is the default because it is robust: weights do not blow up when ``g ~ y0`` in
        some dimension, and the motion changes smoothly with goals on either side of the start.

    Attributes
    ----------
    weights_ : ndarray, shape (n_weights, n_dims)
    speed_weights_ : ndarray, shape (n_speed_weights,)
    length_ : float
    start_, goal_, start_tangent_ : ndarray, shape (n_dims,)
    duration_ : float
    """

    def __init__(self, weights: ArrayLike, speed_weights: ArrayLike, length: float,
                 start: ArrayLike, goal: ArrayLike, *, start_tangent: ArrayLike | None = None,
                 duration: float | None = None, alpha_z: float = 48.0, beta_z: float = 12.0,
                 alpha_x: float = 2.0, scaling: Scaling = "none") -> None:
        self.weights_ = check_array(weights, "weights", 2)
        self.speed_weights_ = check_vector(speed_weights, "speed_weights")
        if min(self.weights_.shape) < 1 or self.speed_weights_.size < 1:
            raise ShapeError(f"Expected weights (n_weights >= 1, n_dims >= 1) and speed_weights "
                             f"(n_speed_weights >= 1,), got shapes {self.weights_.shape} and "
                             f"{self.speed_weights_.shape}")
        d = self.weights_.shape[1]
        length_f = float(length)
        if not (math.isfinite(length_f) and length_f > 0.0):
            raise ZeroLengthError(f"Expected length L > 0, got {length!r}")
        self.length_ = length_f
        self.start_ = check_vector(start, "start", d)
        self.goal_ = check_vector(goal, "goal", d)
        self.start_tangent_ = (np.zeros(d) if start_tangent is None
                               else check_vector(start_tangent, "start_tangent", d))
        self.alpha_z, self.beta_z, self.alpha_x, self.scaling = check_gains(
            alpha_z, beta_z, alpha_x, scaling)
        for a in (self.weights_, self.speed_weights_, self.start_, self.goal_,
                  self.start_tangent_):
            a.setflags(write=False)
        self.duration_ = (self.reproduction_duration() if duration is None
                          else check_positive(duration, "duration"))

    @property
    def n_weights(self) -> int:
        """Number of forcing-term kernels N."""
        return int(self.weights_.shape[0])

    @property
    def n_speed_weights(self) -> int:
        """Number of speed-profile kernels M."""
        return int(self.speed_weights_.size)

    @property
    def n_dims(self) -> int:
        """Number of degrees of freedom d."""
        return int(self.weights_.shape[1])

    def _params(self) -> dict[str, Any]:
        return gain_params(self)

    @classmethod
    def fit(cls, t: ArrayLike, y: ArrayLike, n_weights: int = 20, n_speed_weights: int = 20, *,
            arc_step: float | None = None, alpha_z: float = 48.0, beta_z: float = 12.0,
            alpha_x: float = 2.0, scaling: Scaling = "none",
            speed_fit: SpeedFit = "time", pauses: PauseOption = "refuse",
            pause_speed_fraction: float = PAUSE_SPEED_FRACTION,
            smoothing: float | None = SMOOTHING_WINDOW) -> ALDMP:
        """Learn an AL-DMP from one demonstration (3.34)-(3.51).

        Parameters
        ----------
        t : array-like, shape (K,)
            Strictly increasing time stamps [s]; non-uniform steps and ``t[0] != 0`` are fine.
        y : array-like, shape (K, d) or (K,)
            Positions; ``y[0]`` becomes the start and ``y[-1]`` the goal.
        n_weights, n_speed_weights : int
            Kernels N and M; K >= max(N, M, 3) samples are needed.
        arc_step : float, optional
            ``delta`` of (3.41) in the units of ``y``, ``0 < delta <= L / 4``;
            default ``ARC_STEP_FRACTION * L``.
        alpha_z, beta_z, alpha_x, scaling
            See :class:`ALDMP`.
        speed_fit : {"time", "thesis"}
            "thesis": linear least squares on the speeds (3.49)-(3.51); "time" (default): that
            fit refined so that the reproduced time law matches the demonstration, see
            :func:`skills.speed_profile.speed_weights_from_samples` (the linear fit
            reproduces point-to-point durations only to about 5 %).
        pauses : {"refuse", "remove", "split"}
            What to do where the demonstration stops inside (:mod:`skills.pauses`):
            "refuse" (default, the thesis's condition ``sdot > 0`` of 3.3.1 enforced) raises
            :class:`PauseError`; "remove" cuts the standstills out of the time law first
            (:func:`skills.pauses.remove_standstills`: the path keeps every point where the
            demonstrator moved, the speed profile loses the waits); "split" fits a
            demonstration without pauses as it is and refuses one with pauses, naming its
            regular segments: one demonstration with pauses is several primitives, which
            :meth:`fit_segments` returns.
        pause_speed_fraction : float
            Pause threshold (fraction of the peak speed) of
            :func:`skills.pauses.find_pauses`.
        smoothing : float or None
            Savitzky-Golay window [s] of the speed and arc-length estimate (noise filter,
            :mod:`skills.arclength`); None: unfiltered differences.

        Raises
        ------
        PauseError
            The demonstration stops (or reverses) in the middle (with ``"remove"``: it
            reverses, which no re-timing removes); the message names the times and the fix.
        ZeroLengthError
            The path has numerically zero length.
        TooFewSamplesError, ShapeError, NonFiniteError, TimeError, UnknownOptionError
            Invalid input.
        """
        n = check_count(n_weights, "n_weights")
        m = check_count(n_speed_weights, "n_speed_weights")
        t_arr, y_arr = check_trajectory(t, y, min_samples=max(n, m, 3))
        az, bz, ax, scaling = check_gains(alpha_z, beta_z, alpha_x, scaling)
        check_option(speed_fit, "speed_fit", SPEED_FITS)
        how = check_pause_option(pauses)
        frac, _, _ = check_pause_definition(pause_speed_fraction, 0.0, PAUSE_END_FRACTION)
        smooth = check_smoothing(smoothing)
        _check_length(t_arr, y_arr, smooth)
        if how == "remove":
            idx, t_arr = removal_unchecked(t_arr, y_arr, frac, 0.0, PAUSE_END_FRACTION, smooth)
            y_arr = y_arr[idx]
            if t_arr.size < max(n, m, 3):
                raise TooFewSamplesError(
                    f"Expected at least {max(n, m, 3)} samples of motion, got {t_arr.size} "
                    f"after cutting the standstills out; record more motion or use fewer "
                    f"kernels")
        sdot, s = speeds_and_arc_length(t_arr, y_arr, smooth)
        length = _check_length(t_arr, y_arr, smooth, s)
        runs = pause_index_ranges(t_arr, sdot, s, frac, 0.0, PAUSE_END_FRACTION)
        if runs:
            raise PauseError(_pause_message(t_arr, y_arr, runs, frac, how, smooth))
        delta = core.ARC_STEP_FRACTION * length if arc_step is None else check_positive(
            arc_step, "arc_step")
        if delta > 0.25 * length:
            raise SkillsError(f"Expected arc_step <= L / 4 = {0.25 * length:.6g}, got {delta:.6g}")
        if scaling == "amplitude":
            amp = np.abs(y_arr[-1] - y_arr[0])
            small = amp <= AMPLITUDE_TOL * np.ptp(y_arr, axis=0)
            if np.any(small):
                j = int(np.argmax(small))
                raise SkillsError(
                    f"Expected |goal - start| clearly above zero in every dimension for "
                    f"scaling='amplitude', got {amp[j]:.3g} in dimension {j}; the weights "
                    f"would blow up. Use scaling='none'")
        weights, speed_weights, tangent = aldmp_fit_parameters(
            t_arr, smoothed_positions(t_arr, y_arr, smooth), sdot, s, n, m, delta, az, bz, ax,
            scaling, speed_fit)
        return cls(weights, speed_weights, length, y_arr[0], y_arr[-1], start_tangent=tangent,
                   duration=float(t_arr[-1] - t_arr[0]), alpha_z=az, beta_z=bz, alpha_x=ax,
                   scaling=scaling)

    @classmethod
    def fit_segments(cls, t: ArrayLike, y: ArrayLike, n_weights: int = 20,
                     n_speed_weights: int = 20, *, pause_speed_fraction: float =
                     PAUSE_SPEED_FRACTION, smoothing: float | None = SMOOTHING_WINDOW,
                     **options: Any) -> list[ALDMP]:
        """One AL-DMP per regular segment between the pauses (3.3.1: "segmented into
        constituent parts with nonzero speed"), in time order.

        The segments are those of :func:`skills.pauses.split_at_pauses`; each is fitted with
        :meth:`fit` (``**options``: ``arc_step``, gains, ``scaling``, ``speed_fit``). A
        demonstration without pauses gives a list of one.

        Raises
        ------
        TooFewSamplesError
            A segment is shorter than the kernels need (the message names its times).
        """
        n = check_count(n_weights, "n_weights")
        m = check_count(n_speed_weights, "n_speed_weights")
        t_arr, y_arr = check_trajectory(t, y, min_samples=max(n, m, 3))
        frac, _, _ = check_pause_definition(pause_speed_fraction, 0.0, PAUSE_END_FRACTION)
        smooth = check_smoothing(smoothing)
        out = []
        for ts, ys in split_unchecked(t_arr, y_arr, frac, 0.0, PAUSE_END_FRACTION, smooth):
            try:
                out.append(cls.fit(ts, ys, n, m, pause_speed_fraction=frac, smoothing=smooth,
                                   **options))
            except SkillsError as exc:
                raise type(exc)(f"In the segment t = {ts[0]:.4g} s to {ts[-1]:.4g} s: {exc}"
                                ) from exc
        return out

    def _path_grid(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        return aldmp_path(self.weights_, self.start_, self.goal_, self.start_tangent_,
                          self.length_, self.alpha_z, self.beta_z, self.alpha_x, self.scaling,
                          core.N_GRID)

    def path(self, n_samples: int = 200) -> tuple[FloatArray, FloatArray]:
        """Spatial course ``y(s)`` at ``n_samples`` points uniform in arc length (no timing).

        Returns
        -------
        s : ndarray, shape (n_samples,)
            Arc length from 0 to ``L``.
        y : ndarray, shape (n_samples, n_dims)
        """
        n = check_count(n_samples, "n_samples", minimum=2)
        u, y, z = self._path_grid()
        uq = np.linspace(0.0, 1.0, n)
        return uq * self.length_, hermite(u, y, z, uq)

    def speed(self, x: ArrayLike) -> FloatArray:
        """Speed ``sdot(x)`` (3.48) at phases ``x`` (K,), shape (K,) [unit/s], without the
        reproduction floor."""
        return speed_from_phase(check_vector(x, "x"), self.speed_weights_, self.alpha_x)

    def reproduction_duration(self) -> float:
        """Duration [s] of a reproduction: ``int_0^L ds / sdot`` with the floored speed."""
        t, _ = aldmp_time_law(self.speed_weights_, self.length_, self.alpha_x, core.N_GRID)
        return float(t[-1])

    def rollout(self, dt: float = 0.001) -> tuple[FloatArray, FloatArray]:
        """Reproduction at a constant time step (exact solution of Algorithm 1's equations).

        Parameters
        ----------
        dt : float
            Time step [s].

        Returns
        -------
        t : ndarray, shape (K,)
            ``k dt``, ``t[0] = 0``; the last sample is the first ``k dt`` at or after the
            reproduction duration and holds the end of the path.
        y : ndarray, shape (K, n_dims)
            Positions.
        """
        step = check_positive(dt, "dt")
        path = self._path_grid()
        t_grid, sdot = aldmp_time_law(self.speed_weights_, self.length_, self.alpha_x, core.N_GRID)
        return aldmp_rollout(path, t_grid, sdot, self.length_, step)

    def to_dmp(self, dt: float = 0.001, n_weights: int | None = None) -> DMP:
        """Standard DMP for control, fitted to a reproduction at step ``dt`` (3.3.4).

        Parameters
        ----------
        dt : float
            Sampling step [s] of the synthetic reproduction.
        n_weights : int, optional
            Kernels of the DMP; default ``max(2 * n_weights, 50)`` of this AL-DMP (the
            time-parametrised trajectory has sharper features than the path).

        The reproduction starts moving (at the floored speed of the fitted profile, a few
        percent of its peak), so the DMP starts with that velocity
        (``DMP.fit(..., start="demonstrated")``, :attr:`DMP.start_velocity_`); from rest it
        would lag behind for the first tens of milliseconds (6.5e-4 relative error instead
        of 9e-5, see ``tests/skills/test_aldmp.py``).
        """
        t, y = self.rollout(dt)
        n = max(2 * self.n_weights, 50) if n_weights is None else check_count(n_weights,
                                                                               "n_weights")
        return DMP.fit(t, y, n, alpha_z=self.alpha_z, beta_z=self.beta_z,
                       alpha_x=self.alpha_x, scaling=self.scaling, start="demonstrated")

    def retarget(self, *, start: ArrayLike | None = None, goal: ArrayLike | None = None,
                 length: float | None = None, speed_weights: ArrayLike | None = None) -> ALDMP:
        """Copy with a new start, goal (n_dims,), length ``L`` and/or speed weights (M',).

        The forcing weights and the start tangent are kept (with "amplitude" scaling the
        tangent is stretched by the amplitude ratio and renormalised). ``duration_`` of the
        copy is its own reproduction duration.
        """
        new_start = self.start_ if start is None else check_vector(start, "start", self.n_dims)
        new_goal = self.goal_ if goal is None else check_vector(goal, "goal", self.n_dims)
        tangent = np.array(self.start_tangent_)
        if self.scaling == "amplitude":
            old = self.goal_ - self.start_
            ratio = np.divide(new_goal - new_start, old, out=np.ones_like(old), where=old != 0)
            stretched = tangent * ratio
            norm = float(np.linalg.norm(stretched))
            tangent = stretched / norm if norm > 0.0 else stretched
        return ALDMP(self.weights_, self.speed_weights_ if speed_weights is None
                     else speed_weights, self.length_ if length is None else length,
                     new_start, new_goal, start_tangent=tangent, **self._params())

    def stepper(self, dt: float = 0.001) -> ALDMPStepper:
        """Algorithm 1 (Euler at a constant time step) for a control loop."""
        return ALDMPStepper(self, dt)

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON description that :meth:`from_dict` restores exactly."""
        return {"kind": "aldmp", "weights": self.weights_.tolist(),
                "speed_weights": self.speed_weights_.tolist(), "length": self.length_,
                "start": self.start_.tolist(), "goal": self.goal_.tolist(),
                "start_tangent": self.start_tangent_.tolist(), "duration": self.duration_,
                **self._params()}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ALDMP:
        """Inverse of :meth:`to_dict`."""
        if not isinstance(d, dict) or d.get("kind") != "aldmp":
            got = d.get("kind") if isinstance(d, dict) else type(d).__name__
            raise SkillsError(f"Expected a dict with kind 'aldmp', got {got!r}")
        keys = ("weights", "speed_weights", "length", "start", "goal", "start_tangent",
                "duration", "alpha_z", "beta_z", "alpha_x", "scaling")
        missing = [k for k in keys if k not in d]
        if missing:
            raise SkillsError(f"Expected keys {list(keys)} in an AL-DMP dict, missing {missing}")
        return cls(d["weights"], d["speed_weights"], d["length"], d["start"], d["goal"],
                   start_tangent=d["start_tangent"], duration=d["duration"],
                   alpha_z=d["alpha_z"], beta_z=d["beta_z"], alpha_x=d["alpha_x"],
                   scaling=d["scaling"])

    def __repr__(self) -> str:
        return (f"ALDMP(n_weights={self.n_weights}, n_speed_weights={self.n_speed_weights}, "
                f"n_dims={self.n_dims}, length={self.length_:g}, scaling={self.scaling!r})")



def _check_length(t: FloatArray, y: FloatArray, smoothing: float | None,
                  s: FloatArray | None = None) -> float:
    """The path length ``L`` (3.39), or :class:`ZeroLengthError` when it is numerically 0."""
    if s is None:
        s = speeds_and_arc_length(t, y, smoothing)[1]
    length = float(s[-1])
    scale = float(np.abs(y).max())
    if not length > ZERO_LENGTH_TOL * scale:
        raise ZeroLengthError(
            f"Expected a path of non-zero length, got L = {length:.3g} for coordinates of "
            f"magnitude {scale:.3g}; a demonstration that does not move cannot be "
            f"parametrised by arc length")
    return length


def _pause_message(t: FloatArray, y: FloatArray, runs: list[tuple[int, int]], frac: float,
                   how: str, smoothing: float | None) -> str:
    """The refusal of :meth:`ALDMP.fit` for pauses at ``runs``: when, and what to do."""
    when = describe_pauses(t, runs)
    head = (f"Expected a regular curve (speed above {frac:g} of its peak away from the ends, "
            f"3.3.1), got {len(runs)} pause(s): {when}")
    if how == "remove":
        return (f"{head} even with the standstills cut out: the demonstration reverses its "
                f"direction there; fit one AL-DMP per segment with ALDMP.fit_segments(t, y)")
    if how == "split":
        segments = split_unchecked(t, y, frac, 0.0, PAUSE_END_FRACTION, smoothing)
        spans = ", ".join(f"{ts[0]:.4g}-{ts[-1]:.4g} s" for ts, _ in segments)
        return (f"{head}; it splits into {len(segments)} segments ({spans}), one AL-DMP each: "
                f"ALDMP.fit_segments(t, y)")
    return (f"{head}; pass pauses='remove' to cut the standstills out, or fit one AL-DMP per "
            f"segment with ALDMP.fit_segments(t, y)")
