"""Cartesian DMP: a position DMP (A.38)-(A.41) plus the quaternion DMP of Ude et al. (2014).

The orientation part replaces (A.38)-(A.39) by

    tau eta' = az (bz 2 log(g * q^*) - eta) + F_o(x),    tau q' = 1/2 eta * q,

with ``eta = tau omega`` the scaled angular velocity in the world frame, ``g`` the goal
quaternion and ``2 log(g * q^*)`` the rotation vector from ``q`` to ``g`` along the shortest
path. Position and orientation share the phase (A.40) and the kernels (A.41); there are six
forcing-term columns, ``[x, y, z]`` then ``[omega_x, omega_y, omega_z]``.

Fitting is vectorised (one linear solve for all six columns). The position part rolls out
exactly through :mod:`skills._lti`; the orientation part, which is nonlinear, is integrated by
a fourth-order Runge-Kutta-Munthe-Kaas scheme on S^3 x R^3 (:func:`_orientation_rollout`) with
the forcing term evaluated at the exact phase of every stage, so there is no phase lead.
Poses are ``[x, y, z, qw, qx, qy, qz]`` (quaternion scalar first).
"""

from __future__ import annotations

import math
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .basis import RBFBasis
from .dmp import (
    DMP,
    Scaling,
    check_amplitude,
    check_gains,
    check_regularization,
    dmp_forcing_targets,
    dmp_rollout,
    forcing_weights_from_targets,
    gain_params,
    n_steps_for,
)
from .errors import ShapeError, SkillsError, TimeError, TooFewSamplesError
from .pauses import standstill_removal
from .rotations import (
    check_quaternion,
    compact_axis_angle_from_quaternion,
    make_quaternions_continuous,
    quaternion_conjugate,
    quaternion_multiply,
)
from .validation import (
    as_float_array,
    check_array,
    check_count,
    check_option,
    check_positive,
    check_trajectory,
)

FloatArray = NDArray[np.float64]
CartesianPauses = Literal["keep", "remove"]
CARTESIAN_PAUSES: tuple[str, ...] = ("keep", "remove")


def orientation_forcing_targets(t: FloatArray, q: FloatArray, alpha_z: float, beta_z: float
                                ) -> FloatArray:
    """Forcing-term targets of the quaternion DMP for one demonstration, shape (K, 3).

    ``F_o = tau^2 omega' - az (bz 2 log(g * q^*) - tau omega)`` with ``g = q[-1]``, the world
    angular velocity ``omega = 2 vec(q' * q^*)`` from second-order finite differences of the
    sign-continuous sequence and ``omega'`` from finite differences of ``omega``.

    Parameters
    ----------
    t : ndarray, shape (K,)
        Strictly increasing time stamps [s].
    q : ndarray, shape (K, 4)
        Sign-continuous unit quaternions ``[w, x, y, z]``.
    """
    tau = float(t[-1] - t[0])
    qd = np.gradient(q, t, axis=0, edge_order=2)
    conj = quaternion_conjugate(q)
    # vec(qd * q^*); the finite-difference qd is not a unit quaternion, so write it out.
    w0, v0 = qd[:, :1], qd[:, 1:]
    w1, v1 = conj[:, :1], conj[:, 1:]
    omega = 2.0 * (w0 * v1 + w1 * v0 + np.cross(v0, v1))
    omegad = np.gradient(omega, t, axis=0, edge_order=2)
    err = compact_axis_angle_from_quaternion(quaternion_multiply(q[-1], conj))
    return tau * tau * omegad - alpha_z * (beta_z * err - tau * omega)


def _orientation_rollout(q0: FloatArray, goal: FloatArray, f_full: FloatArray,
                         f_half: FloatArray, alpha_z: float, beta_z: float, h: float
                         ) -> FloatArray:
    """Integrate the quaternion DMP from rest at ``q0`` over ``n`` steps of ``h`` (normalised
    time) with the 4th-order Runge-Kutta-Munthe-Kaas method (Iserles et al., Acta Numerica
    2000, with the commutator corrections ``-[k1, k2]/8`` and ``-[k1, k4]/12``).

    Parameters
    ----------
    q0, goal : ndarray, shape (4,)
        Start and goal unit quaternions.
    f_full : ndarray, shape (n + 1, 3)
        Forcing term at ``u = k h``.
    f_half : ndarray, shape (n, 3)
        Forcing term at ``u = (k + 1/2) h``.
    alpha_z, beta_z, h : float
        Gains and normalised step ``dt / tau``.

    Returns
    -------
    ndarray, shape (n + 1, 4)
        Unit quaternions at ``u = k h``. Plain Python floats: for 4-vectors they are several
        times faster than NumPy calls.
    """
    n = f_half.shape[0]
    out = np.empty((n + 1, 4))
    out[0] = q0
    ff = f_full.tolist()
    fh = f_half.tolist()
    gw, gx, gy, gz = (float(v) for v in goal)
    ab = alpha_z * beta_z
    sqrt, sin, cos, atan2 = math.sqrt, math.sin, math.cos, math.atan2

    def accel(ex: float, ey: float, ez: float, qw: float, qx: float, qy: float, qz: float,
              f: list[float]) -> tuple[float, float, float]:
        # 2 log(g * q^*) along the shortest path, then az (bz e - eta) + F.
        rw = gw * qw + gx * qx + gy * qy + gz * qz
        rx = -gw * qx + gx * qw - gy * qz + gz * qy
        ry = -gw * qy + gx * qz + gy * qw - gz * qx
        rz = -gw * qz - gx * qy + gy * qx + gz * qw
        if rw < 0.0:
            rw, rx, ry, rz = -rw, -rx, -ry, -rz
        s = sqrt(rx * rx + ry * ry + rz * rz)
        c = 2.0 * atan2(s, rw) / s if s > 1e-12 else 2.0 / rw
        return (ab * c * rx - alpha_z * ex + f[0], ab * c * ry - alpha_z * ey + f[1],
                ab * c * rz - alpha_z * ez + f[2])

    def rotate(vx: float, vy: float, vz: float, qw: float, qx: float, qy: float, qz: float
               ) -> tuple[float, float, float, float]:
        # exp(v / 2) * q for a rotation vector v.
        th = sqrt(vx * vx + vy * vy + vz * vz)
        if th > 1e-8:
            cw, k = cos(0.5 * th), sin(0.5 * th) / th
        else:
            cw, k = 1.0 - th * th / 8.0, 0.5 - th * th / 48.0
        ax, ay, az = k * vx, k * vy, k * vz
        return (cw * qw - ax * qx - ay * qy - az * qz, cw * qx + ax * qw + ay * qz - az * qy,
                cw * qy - ax * qz + ay * qw + az * qx, cw * qz + ax * qy - ay * qx + az * qw)

    qw, qx, qy, qz = (float(v) for v in q0)
    ex = ey = ez = 0.0
    for k in range(n):
        # Stage 1.
        a1 = accel(ex, ey, ez, qw, qx, qy, qz, ff[k])
        k1 = (h * ex, h * ey, h * ez)
        # Stage 2: half step along k1.
        e2 = (ex + 0.5 * h * a1[0], ey + 0.5 * h * a1[1], ez + 0.5 * h * a1[2])
        q2 = rotate(0.5 * k1[0], 0.5 * k1[1], 0.5 * k1[2], qw, qx, qy, qz)
        a2 = accel(*e2, *q2, fh[k])
        k2 = (h * e2[0], h * e2[1], h * e2[2])
        # Stage 3: half step along k2 - [k1, k2] / 8.
        e3 = (ex + 0.5 * h * a2[0], ey + 0.5 * h * a2[1], ez + 0.5 * h * a2[2])
        c12 = (k1[1] * k2[2] - k1[2] * k2[1], k1[2] * k2[0] - k1[0] * k2[2],
               k1[0] * k2[1] - k1[1] * k2[0])
        q3 = rotate(0.5 * k2[0] - 0.125 * c12[0], 0.5 * k2[1] - 0.125 * c12[1],
                    0.5 * k2[2] - 0.125 * c12[2], qw, qx, qy, qz)
        a3 = accel(*e3, *q3, fh[k])
        k3 = (h * e3[0], h * e3[1], h * e3[2])
        # Stage 4: full step along k3.
        e4 = (ex + h * a3[0], ey + h * a3[1], ez + h * a3[2])
        q4 = rotate(k3[0], k3[1], k3[2], qw, qx, qy, qz)
        a4 = accel(*e4, *q4, ff[k + 1])
        k4 = (h * e4[0], h * e4[1], h * e4[2])
        c14 = (k1[1] * k4[2] - k1[2] * k4[1], k1[2] * k4[0] - k1[0] * k4[2],
               k1[0] * k4[1] - k1[1] * k4[0])
        v = [(k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]) / 6.0 - c14[i] / 12.0 for i in range(3)]
        qw, qx, qy, qz = rotate(v[0], v[1], v[2], qw, qx, qy, qz)
        nrm = 1.0 / sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        qw, qx, qy, qz = qw * nrm, qx * nrm, qy * nrm, qz * nrm
        s6 = h / 6.0
        ex += s6 * (a1[0] + 2.0 * (a2[0] + a3[0]) + a4[0])
        ey += s6 * (a1[1] + 2.0 * (a2[1] + a3[1]) + a4[1])
        ez += s6 * (a1[2] + 2.0 * (a2[2] + a3[2]) + a4[2])
        out[k + 1] = qw, qx, qy, qz
    return out


def _check_pose(p: ArrayLike, name: str) -> FloatArray:
    """Validated pose (7,); the quaternion is normalised unless it already is to rounding, so
    that a stored pose passes through unchanged (exact ``to_dict`` round trip)."""
    arr = check_array(as_float_array(p, name), name, 1, (7,)).copy()
    q = check_quaternion(arr[3:], name + "[3:]", ndim=1)
    if abs(float(np.linalg.norm(arr[3:])) - 1.0) > 4.0 * np.finfo(np.float64).eps:
        arr[3:] = q
    return arr


class CartesianDMP:
    """Pose DMP: position DMP (A.38)-(A.41) and quaternion DMP (Ude et al. 2014).

    Parameters
    ----------
    weights : array-like, shape (n_weights, 6)
        Forcing-term weights: columns 0-2 position, 3-5 orientation (world frame).
    start, goal : array-like, shape (7,)
        Poses ``[x, y, z, qw, qx, qy, qz]``; the quaternions are normalised.
    duration : float
        ``tau`` [s].
    alpha_z, beta_z, alpha_x : float
        Gains, shared by position and orientation; see :class:`skills.dmp.DMP`.
    scaling : {"none", "amplitude"}
        Amplitude factor of the *position* forcing term (see :class:`skills.dmp.DMP`). The
        orientation forcing term is never scaled: ``g - y0`` has no rotation-invariant analogue.

    Attributes
    ----------
    weights_ : ndarray, shape (n_weights, 6)
    start_, goal_ : ndarray, shape (7,)
    duration_ : float
    """

    def __init__(self, weights: ArrayLike, start: ArrayLike, goal: ArrayLike, duration: float,
                 *, alpha_z: float = 48.0, beta_z: float = 12.0, alpha_x: float = 2.0,
                 scaling: Scaling = "none") -> None:
        w = check_array(as_float_array(weights, "weights"), "weights", 2, (None, 6))
        if w.shape[0] < 1:
            raise ShapeError("Expected weights with shape (n_weights >= 1, 6), got an array of "
                             f"shape {w.shape}")
        self.start_ = _check_pose(start, "start")
        self.goal_ = _check_pose(goal, "goal")
        self._position = DMP(w[:, :3], self.start_[:3], self.goal_[:3], duration,
                             alpha_z=alpha_z, beta_z=beta_z, alpha_x=alpha_x, scaling=scaling)
        self.weights_ = w
        self.duration_ = self._position.duration_
        self.alpha_z = self._position.alpha_z
        self.beta_z = self._position.beta_z
        self.alpha_x = self._position.alpha_x
        self.scaling: Scaling = self._position.scaling
        for a in (self.weights_, self.start_, self.goal_):
            a.setflags(write=False)

    @property
    def n_weights(self) -> int:
        """Number of kernels N per column."""
        return int(self.weights_.shape[0])

    @property
    def position_dmp(self) -> DMP:
        """The position part as a :class:`skills.dmp.DMP` over 3 dimensions."""
        return self._position

    def _params(self) -> dict[str, Any]:
        return gain_params(self)

    @classmethod
    def fit(cls, t: ArrayLike, poses: ArrayLike, n_weights: int = 20, *, alpha_z: float = 48.0,
            beta_z: float = 12.0, alpha_x: float = 2.0, scaling: Scaling = "none",
            regularization: float = 1e-10, pauses: CartesianPauses = "keep") -> CartesianDMP:
        """Learn a Cartesian DMP from one demonstration.

        Parameters
        ----------
        t : array-like, shape (K,)
            Strictly increasing time stamps [s]; non-uniform sampling is allowed.
        poses : array-like, shape (K, 7)
            ``[x, y, z, qw, qx, qy, qz]``. Quaternion signs may jump (``q`` and ``-q`` are the
            same orientation); the sequence is made sign-continuous first.
        n_weights, alpha_z, beta_z, alpha_x, scaling, regularization
            See :meth:`skills.dmp.DMP.fit`.
        pauses : {"keep", "remove"}
            A DMP reproduces a wait as a wait, so "keep" (default) fits the samples as
            recorded; "remove" cuts the standstills out first
            (:func:`skills.pauses.standstill_removal`) on ``[x, y, z, qw, qx, qy, qz]`` of the
            sign-continuous poses: a pose is still when its position and its quaternion both
            are, a quaternion change of 1 counting as 1 m (1 mrad as 0.5 mm). "refuse" and
            "split" do not apply: a DMP has no regularity condition.
        """
        n = check_count(n_weights, "n_weights")
        t_arr, p_arr = check_trajectory(as_float_array(t, "t"), as_float_array(poses, "poses"),
                                        min_samples=max(n, 3), n_dims=7)
        az, bz, ax, scaling = check_gains(alpha_z, beta_z, alpha_x, scaling)
        reg = check_regularization(regularization)
        check_option(pauses, "pauses", CARTESIAN_PAUSES)
        q = make_quaternions_continuous(check_quaternion(p_arr[:, 3:], "poses[:, 3:]", ndim=2))
        pos = p_arr[:, :3]
        if pauses == "remove":
            idx, t_arr = standstill_removal(t_arr, np.concatenate([pos, q], axis=1))
            if idx.size < max(n, 3):
                raise TooFewSamplesError(f"Expected at least {max(n, 3)} samples of motion, "
                                         f"got {idx.size} after cutting the standstills out")
            pos, q = pos[idx], q[idx]
        tau, x, f_pos = dmp_forcing_targets(t_arr, pos, az, bz, ax)
        if scaling == "amplitude":
            check_amplitude(pos)
            f_pos = f_pos / (pos[-1] - pos[0])
        f = np.concatenate([f_pos, orientation_forcing_targets(t_arr, q, az, bz)], axis=1)
        weights = forcing_weights_from_targets(x, f, n, ax, reg)
        start = np.concatenate([pos[0], q[0]])
        goal = np.concatenate([pos[-1], q[-1]])
        return cls(weights, start, goal, tau, alpha_z=az, beta_z=bz, alpha_x=ax,
                   scaling=scaling)

    def rollout(self, dt: float = 0.001, *, run_time: float | None = None
                ) -> tuple[FloatArray, FloatArray]:
        """Open-loop poses at ``t = k dt`` from rest at the start.

        Parameters
        ----------
        dt : float
            Time step [s].
        run_time : float or None
            End time [s], default ``tau``; the time grid is as in :meth:`skills.dmp.DMP.rollout`.

        Returns
        -------
        t : ndarray, shape (K,)
        poses : ndarray, shape (K, 7)
            ``[x, y, z, qw, qx, qy, qz]``; unit quaternions, sign-continuous from the start's.
        """
        dt = check_positive(dt, "dt")
        end = self.duration_ if run_time is None else check_positive(run_time, "run_time")
        n = n_steps_for(end, dt)
        if n < 1:
            raise TimeError(f"Expected dt <= run time {end} s, got dt = {dt} s; use a smaller dt")
        az, bz, ax, tau = self.alpha_z, self.beta_z, self.alpha_x, self.duration_
        t, y, _, _ = dmp_rollout(self.weights_[:, :3], self.start_[:3], self.goal_[:3], tau, dt,
                                 n, az, bz, ax, self.scaling)
        h = dt / tau
        x = np.exp(-ax * (0.5 * h) * np.arange(2 * n + 1))
        f = RBFBasis(self.n_weights, ax).design(x) @ self.weights_[:, 3:]
        q = _orientation_rollout(self.start_[3:], self.goal_[3:], f[::2], f[1::2], az, bz, h)
        return t, np.concatenate([y, q], axis=1)

    def retarget(self, *, start: ArrayLike | None = None, goal: ArrayLike | None = None,
                 duration: float | None = None) -> CartesianDMP:
        """Copy with a new start pose (7,), goal pose (7,) and/or duration [s]; same weights."""
        return CartesianDMP(self.weights_, self.start_ if start is None else start,
                            self.goal_ if goal is None else goal,
                            self.duration_ if duration is None else duration, **self._params())

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON description that :meth:`from_dict` restores exactly."""
        return {"kind": "cartesian_dmp", "weights": self.weights_.tolist(),
                "start": self.start_.tolist(), "goal": self.goal_.tolist(),
                "duration": self.duration_, **self._params()}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> CartesianDMP:
        """Inverse of :meth:`to_dict`."""
        if not isinstance(d, dict) or d.get("kind") != "cartesian_dmp":
            got = d.get("kind") if isinstance(d, dict) else type(d).__name__
            raise SkillsError(f"Expected a dict with kind 'cartesian_dmp', got {got!r}")
        keys = ("weights", "start", "goal", "duration", "alpha_z", "beta_z", "alpha_x",
                "scaling")
        missing = [k for k in keys if k not in d]
        if missing:
            raise SkillsError(f"Expected keys {list(keys)} in a CartesianDMP dict, missing "
                              f"{missing}")
        return cls(d["weights"], d["start"], d["goal"], d["duration"], alpha_z=d["alpha_z"],
                   beta_z=d["beta_z"], alpha_x=d["alpha_x"], scaling=d["scaling"])

    def __repr__(self) -> str:
        return (f"CartesianDMP(n_weights={self.n_weights}, duration={self.duration_:g}, "
                f"scaling={self.scaling!r})")
