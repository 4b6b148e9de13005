"""Discrete dynamic movement primitive in joint or any Euclidean space (A.38)-(A.41).

The transformation system (A.38)-(A.39) and canonical system (A.40),

    tau z' = az (bz (g - y) - z) + F(x),    tau y' = z,    tau x' = -ax x,

are written in normalised time ``u = t / tau``; the phase is then ``x = exp(-ax u)`` in closed
form and the linear part is integrated exactly by :mod:`skills._lti` (first-order hold on the
forcing input). Sample ``k`` of a roll-out is the state at ``t = k dt`` exactly: there is no
one-step phase lead (cf. movement_primitives' ``dmp_step_rk4``).

The module is a thin class, :class:`DMP`, over pure functions (:func:`dmp_fit_weights`,
:func:`dmp_rollout`); the control-loop object :class:`DMPStepper` lives in
:mod:`skills._dmp_stepper` and is re-exported here.
"""

from __future__ import annotations

import math
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._dmp_stepper import TIME_TOL, DMPStepper, amplitude_factor
from ._lti import integrate
from .arclength import velocities
from .basis import RBFBasis
from .errors import ShapeError, SkillsError, TimeError
from .trajectory import Trajectory
from .validation import (
    as_float_array,
    check_array,
    check_count,
    check_option,
    check_positive,
    check_trajectory,
    check_vector,
)

__all__ = ["DMP", "DMPStepper", "dmp_fit_weights", "dmp_forcing_targets", "dmp_rollout",
           "forcing_weights_from_targets", "amplitude_factor", "check_amplitude"]

FloatArray = NDArray[np.float64]
Scaling = Literal["none", "amplitude"]
SCALINGS = ("none", "amplitude")
StartState = Literal["rest", "demonstrated"]
START_STATES = ("rest", "demonstrated")
#: Relative size of ``|g - y0|`` (w.r.t. the demonstrated range) below which "amplitude"
#: scaling refuses to fit: dividing the forcing targets by it would blow the weights up.
AMPLITUDE_TOL = 1e-6



def check_gains(alpha_z: float, beta_z: float, alpha_x: float, scaling: str
                ) -> tuple[float, float, float, Scaling]:
    """Validated gains ``(alpha_z, beta_z, alpha_x, scaling)`` shared by every DMP variant."""
    checked: Scaling = check_option(scaling, "scaling", SCALINGS)  # type: ignore[assignment]
    return (check_positive(alpha_z, "alpha_z"), check_positive(beta_z, "beta_z"),
            check_positive(alpha_x, "alpha_x"), checked)


def check_regularization(regularization: float) -> float:
    """The ridge factor of :func:`dmp_fit_weights` as a float >= 0, else :class:`SkillsError`."""
    reg = float(regularization)
    if not math.isfinite(reg) or reg < 0.0:
        raise SkillsError(f"Expected regularization >= 0, got {regularization!r}")
    return reg


def gain_params(p: DMP | Any) -> dict[str, Any]:
    """The gain keyword arguments of primitive ``p`` (for copies and :meth:`to_dict`)."""
    return {"alpha_z": p.alpha_z, "beta_z": p.beta_z, "alpha_x": p.alpha_x,
            "scaling": p.scaling}


def check_amplitude(y: FloatArray) -> None:
    """Raise :class:`SkillsError` if ``|y[-1] - y[0]|`` is tiny against the demonstrated range
    in some dimension of ``y`` (K, d): "amplitude" scaling would divide by it."""
    amp = np.abs(y[-1] - y[0])
    small = amp <= AMPLITUDE_TOL * np.ptp(y, axis=0)
    if np.any(small):
        j = int(np.argmax(small))
        raise SkillsError(
            f"Expected |goal - start| clearly above zero in every dimension for "
            f"scaling='amplitude', got {amp[j]:.3g} in dimension {j} (demonstrated range "
            f"{np.ptp(y[:, j]):.3g}); the weights would blow up. Use scaling='none'")


def dmp_forcing_targets(t: FloatArray, y: FloatArray, alpha_z: float, beta_z: float,
                        alpha_x: float) -> tuple[float, FloatArray, FloatArray]:
    """Phase and forcing-term targets of one demonstration (A.38 solved for ``F``).

    Derivatives come from second-order finite differences on the (possibly non-uniform)
    time stamps (``np.gradient(..., edge_order=2)``); the target is
    ``F_k = tau^2 ydd_k - az (bz (g - y_k) - tau yd_k)`` with ``g = y[-1]``.

    Parameters
    ----------
    t : ndarray, shape (K,)
        Strictly increasing time stamps [s], K >= 3.
    y : ndarray, shape (K, d)
        Demonstrated positions.
    alpha_z, beta_z, alpha_x : float
        Gains of (A.38) and (A.40).

    Returns
    -------
    tau : float
        Demonstrated duration ``t[-1] - t[0]`` [s].
    x : ndarray, shape (K,)
        Phase at the samples.
    f : ndarray, shape (K, d)
        Forcing-term targets (without any amplitude factor).
    """
    tau = float(t[-1] - t[0])
    yd = np.gradient(y, t, axis=0, edge_order=2)
    ydd = np.gradient(yd, t, axis=0, edge_order=2)
    x = np.exp(-alpha_x * (t - t[0]) / tau)
    f = tau * tau * ydd - alpha_z * (beta_z * (y[-1] - y) - tau * yd)
    return tau, x, f


def dmp_fit_weights(t: FloatArray, y: FloatArray, n_weights: int, alpha_z: float,
                    beta_z: float, alpha_x: float, scaling: str, regularization: float
                    ) -> tuple[FloatArray, float]:
    """Least-squares weights of (A.41) for all dimensions at once (one linear solve).

    Solves ``(P^T P + lam I) W = P^T (F / S)`` with ``P`` the (K, N) regressor matrix and
    ``lam = regularization * trace(P^T P) / N`` (a relative ridge term that only guards
    against a singular normal matrix; it does not bias a well-posed fit measurably).
    Inputs are trusted (see :meth:`DMP.fit` for the checked entry point).

    Returns
    -------
    weights : ndarray, shape (n_weights, d)
    tau : float
        Demonstrated duration [s].
    """
    tau, x, f = dmp_forcing_targets(t, y, alpha_z, beta_z, alpha_x)
    if scaling == "amplitude":
        f = f / (y[-1] - y[0])
    return forcing_weights_from_targets(x, f, n_weights, alpha_x, regularization), tau


def forcing_weights_from_targets(x: FloatArray, f: FloatArray, n_weights: int, alpha_x: float,
                                 regularization: float) -> FloatArray:
    """Ridge least-squares weights (N, d) mapping the regressors at phases ``x`` (K,) to the
    targets ``f`` (K, d), with the relative ridge term of :func:`dmp_fit_weights`."""
    p = RBFBasis(n_weights, alpha_x).design(x)
    a = p.T @ p
    lam = regularization * float(np.trace(a)) / n_weights
    a[np.diag_indices_from(a)] += lam
    return np.linalg.solve(a, p.T @ f).astype(np.float64, copy=False)


def n_steps_for(duration: float, dt: float) -> int:
    """Number of whole steps ``n`` with ``n dt <= duration`` (up to a 1e-9 s tolerance)."""
    return int(math.floor((duration + TIME_TOL) / dt))


def dmp_rollout(weights: FloatArray, start: FloatArray, goal: FloatArray, tau: float,
                dt: float, n_steps: int, alpha_z: float, beta_z: float, alpha_x: float,
                scaling: str, start_velocity: FloatArray | None = None
                ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Exact open-loop roll-out from ``start`` with velocity ``start_velocity`` (d,) [unit/s]
    (None: from rest), i.e. ``z(0) = tau ydot(0)`` of (A.39); inputs are trusted.

    Returns
    -------
    t : ndarray, shape (n_steps + 1,)
        ``k dt`` [s].
    y, z, f : ndarray, shape (n_steps + 1, d)
        Position, scaled velocity ``z = tau dy/dt`` and forcing term at ``t``.
    """
    h = dt / tau
    t = np.arange(n_steps + 1, dtype=np.float64) * dt
    x = np.exp(-alpha_x * h * np.arange(n_steps + 1))
    f = RBFBasis(weights.shape[0], alpha_x).design(x) @ weights
    f *= amplitude_factor(start, goal, scaling)
    w = f + alpha_z * beta_z * goal
    z0 = np.zeros_like(start) if start_velocity is None else tau * start_velocity
    y, z = integrate(w, start, z0, alpha_z, beta_z, h)
    return t, y, z, f


class DMP:
    """Discrete DMP (A.38)-(A.41) with Gaussian kernels in phase (3.46)-(3.47).

    Parameters
    ----------
    weights : array-like, shape (n_weights, n_dims)
        Forcing-term weights ``w_i`` (A.41), one column per degree of freedom.
    start : array-like, shape (n_dims,)
        Initial position ``y0``; roll-outs start at rest there.
    goal : array-like, shape (n_dims,)
        Attractor point ``g``.
    duration : float
        Time constant ``tau`` [s] (the demonstrated duration after :meth:`fit`).
    start_velocity : array-like, shape (n_dims,), optional
        Velocity ``ydot(0)`` [unit/s] that roll-outs and the stepper start with, i.e. the
        initial state ``z(0) = tau ydot(0)`` of (A.38)-(A.39); default zeros (from rest).
        The thesis's DMP starts at rest; a trajectory that is already moving at ``t = 0``
        (the reproduction of an AL-DMP, whose speed profile starts at a few percent of its
        peak, 3.3.4) is matched from the first sample only with its own start velocity.
    alpha_z, beta_z : float
        Gains of (A.38); ``alpha_z = 4 beta_z`` is critically damped.
    alpha_x : float
        Phase decay of (A.40); the phase reaches ``exp(-alpha_x)`` at ``t = tau``.
    scaling : {"none", "amplitude"}
        Amplitude factor ``S`` of the forcing term ``F = S sum_i w_i Psi_i x / sum Psi``.
        "amplitude" is ``S = diag(g - y0)`` as printed in (A.41) and (3.36): the forcing term
        scales with the movement amplitude. "none" (the default, the JSI form) is ``S = I``.
        It is the default because it is robust: with "amplitude", a demonstration whose goal
        lies close to its start in some dimension yields huge weights (the targets are divided
        by ``g - y0``), and a retargeted goal on the other side of the start mirrors the whole
        shape; with "none", weights stay bounded and the motion changes smoothly with the goal.

    Attributes
    ----------
    weights_ : ndarray, shape (n_weights, n_dims)
    start_, goal_, start_velocity_ : ndarray, shape (n_dims,)
    duration_ : float
        ``tau`` [s].

    Notes
    -----
    Roll-outs start at rest (``z = 0``), so a demonstration that starts moving is matched
    only after a short transient. With the thesis' ``alpha_x = 2`` the phase is still
    ``exp(-2) = 0.135`` at ``t = tau``; beyond ``tau`` the forcing term decays with the phase
    and the state converges to ``g`` on that time scale (see ``run_time`` of :meth:`rollout`).
    With ``scaling="none"`` the weights carry the goal attraction they cancel near the start
    (about ``-az bz (g - y0)`` at ``x = 1``), so they are of the order of a few hundred times
    the amplitude.
    """

    def __init__(self, weights: ArrayLike, start: ArrayLike, goal: ArrayLike, duration: float,
                 *, start_velocity: ArrayLike | None = None, alpha_z: float = 48.0,
                 beta_z: float = 12.0, alpha_x: float = 2.0, scaling: Scaling = "none"
                 ) -> None:
        self.weights_ = check_array(weights, "weights", 2)
        if self.weights_.shape[0] < 1 or self.weights_.shape[1] < 1:
            raise ShapeError(f"Expected weights with shape (n_weights >= 1, n_dims >= 1), got "
                             f"an array of shape {self.weights_.shape}")
        n_dims = self.weights_.shape[1]
        self.start_ = check_vector(start, "start", n_dims)
        self.goal_ = check_vector(goal, "goal", n_dims)
        self.start_velocity_ = (np.zeros(n_dims) if start_velocity is None
                                else check_vector(start_velocity, "start_velocity", n_dims))
        self.duration_ = check_positive(duration, "duration")
        self.alpha_z, self.beta_z, self.alpha_x, self.scaling = check_gains(
            alpha_z, beta_z, alpha_x, scaling)
        for a in (self.weights_, self.start_, self.goal_, self.start_velocity_):
            a.setflags(write=False)

    @property
    def n_weights(self) -> int:
        """Number of kernels N per dimension."""
        return int(self.weights_.shape[0])

    @property
    def n_dims(self) -> int:
        """Number of degrees of freedom d."""
        return int(self.weights_.shape[1])

    def _params(self) -> dict[str, Any]:
        return gain_params(self)

    @classmethod
    def fit(cls, t: ArrayLike, y: ArrayLike, n_weights: int = 20, *, alpha_z: float = 48.0,
            beta_z: float = 12.0, alpha_x: float = 2.0, scaling: Scaling = "none",
            regularization: float = 1e-10, start: StartState = "rest") -> DMP:
        """Learn a DMP from one demonstration.

        Parameters
        ----------
        t : array-like, shape (K,)
            Strictly increasing time stamps [s]; non-uniform sampling is allowed.
        y : array-like, shape (K, d) or (K,)
            Demonstrated positions; ``y[0]`` becomes the start and ``y[-1]`` the goal.
        n_weights : int
            Kernels N per dimension; K >= max(N, 3) samples are needed.
        alpha_z, beta_z, alpha_x, scaling
            See :class:`DMP`.
        regularization : float
            Relative ridge term ``lam / mean(diag(P^T P))`` of the least-squares fit, >= 0.
            The default 1e-10 only guards against a singular normal matrix.
        start : {"rest", "demonstrated"}
            Initial state of the roll-outs: at rest (default, (A.38)-(A.39) as in the thesis)
            or with the demonstrated start velocity (:attr:`start_velocity_`, estimated as
            :func:`skills.arclength.velocities` does, i.e. noise-filtered when the samples are
            noisy). The forcing targets are those of the demonstrated state either way.
        """
        n = check_count(n_weights, "n_weights")
        t_arr, y_arr = check_trajectory(as_float_array(t, "t"), as_float_array(y, "y"),
                                        min_samples=max(n, 3))
        az, bz, ax, scaling = check_gains(alpha_z, beta_z, alpha_x, scaling)
        reg = check_regularization(regularization)
        if scaling == "amplitude":
            check_amplitude(y_arr)
        check_option(start, "start", START_STATES)
        weights, tau = dmp_fit_weights(t_arr, y_arr, n, az, bz, ax, scaling, reg)
        yd0 = velocities(t_arr, y_arr)[0] if start == "demonstrated" else None
        return cls(weights, y_arr[0], y_arr[-1], tau, start_velocity=yd0, alpha_z=az,
                   beta_z=bz, alpha_x=ax, scaling=scaling)

    def forcing(self, x: ArrayLike) -> FloatArray:
        """Forcing term ``F(x)`` (A.41) at phases ``x`` (K,), shape (K, n_dims)."""
        x_arr = check_vector(x, "x")
        f = RBFBasis(self.n_weights, self.alpha_x).design(x_arr) @ self.weights_
        return f * amplitude_factor(self.start_, self.goal_, self.scaling)

    def _rollout(self, dt: float, run_time: float | None
                 ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        dt = check_positive(dt, "dt")
        end = self.duration_ if run_time is None else check_positive(run_time, "run_time")
        n = n_steps_for(end, dt)
        if n < 1:
            raise TimeError(f"Expected dt <= run time {end} s, got dt = {dt} s; use a smaller dt")
        return dmp_rollout(self.weights_, self.start_, self.goal_, self.duration_, dt, n,
                           self.alpha_z, self.beta_z, self.alpha_x, self.scaling,
                           self.start_velocity_)

    def rollout(self, dt: float = 0.001, *, run_time: float | None = None
                ) -> tuple[FloatArray, FloatArray]:
        """Open-loop positions at ``t = k dt`` from the start (at rest, or moving with
        :attr:`start_velocity_`).

        Parameters
        ----------
        dt : float
            Time step [s].
        run_time : float or None
            End time [s], default ``tau``. Beyond ``tau`` the system keeps converging to the
            goal (the phase, and with it the forcing term, keeps decaying).

        Returns
        -------
        t : ndarray, shape (K,)
            ``k dt`` for every ``k`` with ``k dt <= run_time`` (1e-9 s tolerance): ``t[0] = 0``
            and ``t[-1] = run_time`` when it is a whole number of steps, otherwise the last
            step before it.
        y : ndarray, shape (K, n_dims)
            Positions. With ``dt`` equal to a uniform demonstration's step, sample ``k`` lines up
            with demonstration sample ``k``.
        """
        t, y, _, _ = self._rollout(dt, run_time)
        return t, y

    def rollout_states(self, dt: float = 0.001, *, run_time: float | None = None
                       ) -> Trajectory:
        """Like :meth:`rollout` but with velocity ``yd = z / tau`` and acceleration ``ydd``
        evaluated from (A.38) at each sample."""
        t, y, z, f = self._rollout(dt, run_time)
        tau = self.duration_
        ydd = (self.alpha_z * (self.beta_z * (self.goal_ - y) - z) + f) / (tau * tau)
        return Trajectory(t=t, y=y, yd=z / tau, ydd=ydd)

    def retarget(self, *, start: ArrayLike | None = None, goal: ArrayLike | None = None,
                 duration: float | None = None) -> DMP:
        """Copy with a new start (n_dims,), goal (n_dims,) and/or duration ``tau`` [s]; same
        weights. Changing ``tau`` scales time exactly: a roll-out with ``c tau`` at ``c dt``
        gives the same samples."""
        return DMP(self.weights_, self.start_ if start is None else start,
                   self.goal_ if goal is None else goal,
                   self.duration_ if duration is None else duration,
                   start_velocity=self.start_velocity_, **self._params())

    def stepper(self, dt: float = 0.001) -> DMPStepper:
        """A control-loop integrator with step ``dt`` [s]; see :class:`DMPStepper`."""
        return DMPStepper(self, dt)

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON description that :meth:`from_dict` restores exactly."""
        d: dict[str, Any] = {"kind": "dmp", "weights": self.weights_.tolist(),
                             "start": self.start_.tolist(), "goal": self.goal_.tolist(),
                             "duration": self.duration_, **self._params()}
        if np.any(self.start_velocity_ != 0.0):       # optional key: old payloads stay valid
            d["start_velocity"] = self.start_velocity_.tolist()
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> DMP:
        """Inverse of :meth:`to_dict`."""
        if not isinstance(d, dict) or d.get("kind") != "dmp":
            got = d.get("kind") if isinstance(d, dict) else type(d).__name__
            raise SkillsError(f"Expected a dict with kind 'dmp', got {got!r}")
        keys = ("weights", "start", "goal", "duration", "alpha_z", "beta_z", "alpha_x",
                "scaling")
        missing = [k for k in keys if k not in d]
        if missing:
            raise SkillsError(f"Expected keys {list(keys)} in a DMP dict, missing {missing}")
        return cls(d["weights"], d["start"], d["goal"], d["duration"],
                   start_velocity=d.get("start_velocity"), alpha_z=d["alpha_z"],
                   beta_z=d["beta_z"], alpha_x=d["alpha_x"], scaling=d["scaling"])

    def __repr__(self) -> str:
        return (f"DMP(n_weights={self.n_weights}, n_dims={self.n_dims}, "
                f"duration={self.duration_:g}, scaling={self.scaling!r})")
