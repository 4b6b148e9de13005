"""Synthetic data sets that replicate the thesis's skill-learning experiments (4.3.1, 4.4).

Everything is generated from an ``rng: np.random.Generator`` argument; no files are read.

Reaching set (thesis 4.3.1, :func:`reaching_dataset`)
    100 planar reaches of about 0.5 m from one start point to goals on a jittered 10 x 10
    grid. Each path is mirror-symmetric about the perpendicular bisector of its chord,
    ``P(p) = p0 + p (g - p0) + b(p) n``, with ``b(p) = h1 sin(pi p) + h3 sin(3 pi p)`` and
    ``n`` the unit normal of the chord; so its apex, the via point, lies exactly at
    ``s = L/2``. The bulges ``h1, h3`` are smooth functions of the goal. Each demonstration is
    taught with its own human-like, non-linear timing law (a minimum-jerk bell composed with a
    random monotone warp, random duration), so the via point is reached at different times while
    the spatial course is unchanged. The Cartesian path is converted to joint space of the
    redundant planar 4-link arm :class:`PlanarArm4` (see there for the redundancy resolution).
    The query is the 2-D final point.

Recognition set (thesis 4.4, :func:`recognition_dataset`)
    805 reaches of a 2-link planar arm, 5 classes x 161: class ``c`` reaches a distance
    ``d_c`` in x, the 161 members differ in their final y. Every original trajectory has the
    same minimum-jerk timing. :func:`warp_progress` implements the thesis's non-linear temporal
    scaling of the test data (speed multiplied by ``2(t+1) exp((t+1)^2 - 2)``), i.e. the time map
    ``g(u) = exp((u+1)^2 - 2)`` renormalised to map [0, 1] onto [0, 1].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


def minimum_jerk_progress(u: FloatArray) -> FloatArray:
    """Minimum-jerk progress ``10u^3 - 15u^4 + 6u^5`` on ``u`` in [0, 1] (A.20)."""
    return u * u * u * (10.0 + u * (-15.0 + 6.0 * u))


def minimum_jerk(t: FloatArray, start: FloatArray, goal: FloatArray, duration: float
                 ) -> FloatArray:
    """Minimum-jerk motion from ``start`` to ``goal`` (d,) at times ``t`` (K,), shape (K, d)."""
    u = np.clip(t / duration, 0.0, 1.0)
    return start + minimum_jerk_progress(u)[:, None] * (goal - start)


def warp_progress(u: FloatArray) -> FloatArray:
    """Thesis 4.4 time map: ``G(u) = (g(u) - g(0)) / (g(1) - g(0))``, ``g(u) = exp((u+1)^2-2)``.

    ``dG/du`` is proportional to ``2(u+1) exp((u+1)^2 - 2)``, the thesis's speed factor; a
    trajectory ``y(t)`` of duration T is re-timed as ``y_w(t) = y(T G(t / T))``.
    """
    g0, g1 = np.exp(-1.0), np.exp(2.0)
    return (np.exp((u + 1.0) ** 2 - 2.0) - g0) / (g1 - g0)


# --------------------------------------------------------------------------------------------
# Kinematics


def two_link_ik(p: FloatArray, l1: float, l2: float) -> FloatArray:
    """Elbow-up inverse kinematics of a planar 2-link arm at the origin.

    Parameters
    ----------
    p : ndarray, shape (K, 2)
        Tip positions [m], ``|l1 - l2| < |p| < l1 + l2``.
    l1, l2 : float
        Link lengths [m].

    Returns
    -------
    ndarray, shape (K, 2)
        Absolute link angles ``[theta1, theta2]`` [rad] (theta2 = theta1 + elbow angle).
    """
    r2 = np.sum(p * p, axis=1)
    c = (r2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    elbow = np.arccos(np.clip(c, -1.0, 1.0))
    th1 = np.arctan2(p[:, 1], p[:, 0]) - np.arctan2(l2 * np.sin(elbow), l1 + l2 * np.cos(elbow))
    return np.column_stack([th1, th1 + elbow])


@dataclass(frozen=True)
class PlanarArm2:
    """Planar 2-link arm (thesis 4.4: "a simulated robot with two degrees of freedom").

    Joint vector ``q = [q1, q2]``: shoulder angle and relative elbow angle [rad].
    """

    l1: float = 0.35
    l2: float = 0.30

    def ik(self, p: FloatArray) -> FloatArray:
        """Joint angles (K, 2) [rad] reaching tip positions ``p`` (K, 2) [m], elbow up."""
        th = two_link_ik(p, self.l1, self.l2)
        return np.column_stack([th[:, 0], th[:, 1] - th[:, 0]])

    def fk(self, q: FloatArray) -> FloatArray:
        """Tip positions (K, 2) [m] of joint angles ``q`` (K, 2) [rad]."""
        a1 = q[:, 0]
        a2 = a1 + q[:, 1]
        return np.column_stack([self.l1 * np.cos(a1) + self.l2 * np.cos(a2),
                                self.l1 * np.sin(a1) + self.l2 * np.sin(a2)])


@dataclass(frozen=True)
class PlanarArm4:
    """Redundant planar 4-link arm standing in for the humanoid shoulder-elbow chain (4.3.1).

    Links ``l1`` (shoulder girdle), ``l2`` (upper arm), ``l3`` (forearm), ``l4`` (hand); joint
    vector ``q = [q1, q2, q3, q4]`` of relative angles [rad]. The two redundant degrees of freedom
    are resolved by a fixed rule, so the IK is a smooth closed-form function of the hand point
    ``p``: the first link points at ``atan2(p) + psi_offset`` and the hand link at
    ``atan2(p) + phi_offset``; the remaining upper-arm/forearm pair is an elbow-up 2-link IK from
    the end of link 1 to the wrist ``p - l4 [cos phi, sin phi]``. Distances to the wrist stay
    inside (0, l2 + l3) on the data set's workspace, so no joint path passes a singularity.
    """

    l1: float = 0.15
    l2: float = 0.27
    l3: float = 0.27
    l4: float = 0.08
    psi_offset: float = -0.8
    phi_offset: float = 0.3

    def ik(self, p: FloatArray) -> FloatArray:
        """Joint angles (K, 4) [rad] reaching hand points ``p`` (K, 2) [m]."""
        bearing = np.arctan2(p[:, 1], p[:, 0])
        psi = bearing + self.psi_offset
        phi = bearing + self.phi_offset
        e1 = self.l1 * np.column_stack([np.cos(psi), np.sin(psi)])
        wrist = p - self.l4 * np.column_stack([np.cos(phi), np.sin(phi)])
        th = two_link_ik(wrist - e1, self.l2, self.l3)
        return np.column_stack([psi, th[:, 0] - psi, th[:, 1] - th[:, 0], phi - th[:, 1]])

    def fk(self, q: FloatArray) -> FloatArray:
        """Hand points (K, 2) [m] of joint angles ``q`` (K, 4) [rad]."""
        a = np.cumsum(q, axis=1)
        lengths = np.array([self.l1, self.l2, self.l3, self.l4])
        return np.column_stack([np.cos(a) @ lengths, np.sin(a) @ lengths])


# --------------------------------------------------------------------------------------------
# Reaching set (4.3.1)


@dataclass(frozen=True)
class ReachingDataset:
    """Demonstrations of :func:`reaching_dataset`.

    Attributes
    ----------
    demos : list of (t (K_i,), q (K_i, 4))
        Joint-space demonstrations [s], [rad].
    queries : ndarray, shape (n, 2)
        Final hand points [m] (the LWR query).
    paths : list of ndarray, shape (n_path, 2)
        True Cartesian paths [m] at uniform arc-length fractions ``linspace(0, 1, n_path)``.
    vias : ndarray, shape (n, 2)
        Via points [m] (at ``s = L/2``).
    lengths : ndarray, shape (n,)
        Cartesian path lengths L [m].
    interior : ndarray of int
        Indices of the demonstrations whose query lies strictly inside the taught region
        (the inner 8 x 8 of the 10 x 10 grid): the leave-one-out test cases.
    arm : PlanarArm4
    """

    demos: list[tuple[FloatArray, FloatArray]]
    queries: FloatArray
    paths: list[FloatArray]
    vias: FloatArray
    lengths: FloatArray
    interior: IntArray
    arm: PlanarArm4


REACH_START = np.array([0.35, -0.25])


def _reach_curve(p: FloatArray, goal: FloatArray) -> FloatArray:
    """Symmetric reaching path ``P(p)`` (K, 2) for path parameter ``p`` (K,) in [0, 1]."""
    chord = goal - REACH_START
    normal = np.array([-chord[1], chord[0]]) / np.linalg.norm(chord)
    # Bulge away from the body, larger for reaches to the left; a small S-wobble (both terms are
    # symmetric about p = 1/2, which puts the apex at half the arc length).
    h1 = 0.06 + 0.25 * (goal[0] - 0.20)
    h3 = 0.012 + 0.05 * (goal[1] - 0.15)
    b = h1 * np.sin(np.pi * p) + h3 * np.sin(3.0 * np.pi * p)
    return REACH_START + p[:, None] * chord - b[:, None] * normal


def _arc_table(goal: FloatArray, n: int = 20001) -> tuple[FloatArray, FloatArray]:
    """Path parameter ``p`` (n,) and cumulative chord length ``s`` (n,) of a reaching path."""
    p = np.linspace(0.0, 1.0, n)
    xy = _reach_curve(p, goal)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))])
    return p, s


def human_timing(u: FloatArray, a: float, b: float) -> FloatArray:
    """Non-linear, human-like timing law ``sigma(u)`` (arc-length fraction at time fraction u).

    A minimum-jerk bell composed with the monotone warp ``w(u) = u + a u (1 - u) + b u (1 - u)
    (1 - 2u)`` (|a| < 1, |b| < 0.5 keep it strictly increasing): the velocity peak moves early or
    late and becomes skewed, as in human reaches of varying pace.
    """
    w = u + a * u * (1.0 - u) + b * u * (1.0 - u) * (1.0 - 2.0 * u)
    return minimum_jerk_progress(w)


def reaching_dataset(rng: np.random.Generator, *, n_side: int = 10, dt: float = 0.002,
                     n_path: int = 201, arm: PlanarArm4 | None = None) -> ReachingDataset:
    """Thesis 4.3.1 replica: ``n_side**2`` joint-space reaches through a via point at s = L/2.

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of goal jitter, timing laws and durations.
    n_side : int
        Goals on an ``n_side x n_side`` grid over x in [0.20, 0.50], y in [0.15, 0.35] m,
        each jittered by up to +-5 mm.
    dt : float
        Sampling step of the demonstrations [s].
    n_path : int
        Samples of the true Cartesian paths (uniform arc length).
    arm : PlanarArm4 or None
        Kinematics; default :class:`PlanarArm4()`.
    """
    arm = PlanarArm4() if arm is None else arm
    gx, gy = np.meshgrid(np.linspace(0.20, 0.50, n_side), np.linspace(0.15, 0.35, n_side),
                         indexing="ij")
    goals = np.column_stack([gx.ravel(), gy.ravel()]) + rng.uniform(-0.005, 0.005,
                                                                    (n_side * n_side, 2))
    demos: list[tuple[FloatArray, FloatArray]] = []
    paths: list[FloatArray] = []
    vias = np.empty_like(goals)
    lengths = np.empty(goals.shape[0])
    frac = np.linspace(0.0, 1.0, n_path)
    for i, goal in enumerate(goals):
        p_tab, s_tab = _arc_table(goal)
        length = float(s_tab[-1])
        duration = rng.uniform(0.8, 2.0)
        a, b = rng.uniform(-0.6, 0.6), rng.uniform(-0.3, 0.3)
        t = np.asarray(np.arange(int(round(duration / dt)) + 1) * dt, dtype=np.float64)
        sigma = human_timing(t / t[-1], a, b)
        xy = _reach_curve(np.interp(sigma * length, s_tab, p_tab), goal)
        demos.append((t, arm.ik(xy)))
        paths.append(_reach_curve(np.interp(frac * length, s_tab, p_tab), goal))
        vias[i] = _reach_curve(np.array([0.5]), goal)[0]
        lengths[i] = length
    ii, jj = np.meshgrid(np.arange(n_side), np.arange(n_side), indexing="ij")
    inner = ((ii > 0) & (ii < n_side - 1) & (jj > 0) & (jj < n_side - 1)).ravel()
    return ReachingDataset(demos=demos, queries=goals, paths=paths, vias=vias, lengths=lengths,
                           interior=np.flatnonzero(inner).astype(np.int64), arm=arm)


def resample_by_arc_length(xy: FloatArray, n: int) -> FloatArray:
    """Resample a polyline ``xy`` (K, m) at ``n`` uniform fractions of its chord length."""
    seg = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    keep = np.concatenate([[True], seg > 0.0])
    s, xy = s[keep], xy[keep]
    target = np.linspace(0.0, s[-1], n)
    return np.column_stack([np.interp(target, s, xy[:, j]) for j in range(xy.shape[1])])


# --------------------------------------------------------------------------------------------
# Recognition set (4.4)


@dataclass(frozen=True)
class RecognitionDataset:
    """Trajectories of :func:`recognition_dataset`.

    Attributes
    ----------
    t : ndarray, shape (K,)
        Common time stamps [s] (the same for original and warped trajectories).
    original, warped : list of ndarray, shape (K, 2)
        Joint-space trajectories [rad]: minimum-jerk timing, and the same paths re-timed with
        :func:`warp_progress`.
    labels : ndarray of int, shape (n,)
        Class 0..4 (reach distance in x).
    arm : PlanarArm2
    """

    t: FloatArray
    original: list[FloatArray]
    warped: list[FloatArray]
    labels: IntArray
    arm: PlanarArm2


RECOGNITION_START = np.array([0.20, -0.20])
RECOGNITION_DISTANCES = (0.10, 0.15, 0.20, 0.25, 0.30)


def _recognition_curve(p: FloatArray, goal: FloatArray, bulge: float) -> FloatArray:
    chord = goal - RECOGNITION_START
    normal = np.array([-chord[1], chord[0]]) / np.linalg.norm(chord)
    return RECOGNITION_START + p[:, None] * chord + (bulge * np.sin(np.pi * p))[:, None] * normal


def _dwell_progress(p: FloatArray, dt: float, start: int, n_dwell: int) -> FloatArray:
    """Progress ``p`` (K,) with ``n_dwell`` samples of standstill inserted after sample
    ``start`` (the motion stops there and goes on afterwards)."""
    return np.concatenate([p[:start + 1], np.full(n_dwell, p[start]), p[start + 1:]])


def recognition_dataset(rng: np.random.Generator, *, n_per_class: int = 161,
                        n_samples: int = 201, duration: float = 1.0,
                        arm: PlanarArm2 | None = None, dwell_fraction: float = 0.0,
                        dwell: tuple[float, float] = (0.1, 0.5), noise: float = 0.0
                        ) -> RecognitionDataset:
    """Thesis 4.4 replica: 5 classes of reaches x ``n_per_class``, original and warped.

    Class ``c`` ends at ``x = 0.20 + d_c`` (``d_c`` in :data:`RECOGNITION_DISTANCES`); the
    final y of the members spans [-0.05, 0.25] m (evenly, plus a +-0.5 mm jitter from ``rng``)
    and the path bows out by ``0.03 + 0.04 (y_f + 0.05)`` m. The thesis's experiment is
    noiseless otherwise; for issue 14, ``dwell_fraction`` of the trajectories (drawn at
    random, the same ones in both sets) stop mid-path for a random dwell in ``dwell`` [s]
    (at 30-70 % of the duration; the trajectory gets longer by the dwell, same sample rate),
    and white noise of standard deviation ``noise`` [m] is added to the Cartesian points
    before the inverse kinematics (then ``t`` is the time stamps of the longest trajectory;
    each one uses its first ``len(y)`` stamps).
    """
    arm = PlanarArm2() if arm is None else arm
    dt = duration / (n_samples - 1)
    t = np.linspace(0.0, duration, n_samples)
    u = t / duration
    p_orig = minimum_jerk_progress(u)
    p_warp = minimum_jerk_progress(warp_progress(u))
    original: list[FloatArray] = []
    warped: list[FloatArray] = []
    labels: list[int] = []
    y_final = np.linspace(-0.05, 0.25, n_per_class)
    longest = n_samples
    for c, dist in enumerate(RECOGNITION_DISTANCES):
        jitter = rng.uniform(-0.0005, 0.0005, n_per_class)
        for yf in y_final + jitter:
            goal = np.array([RECOGNITION_START[0] + dist, yf])
            bulge = 0.03 + 0.04 * (yf + 0.05)
            po, pw = p_orig, p_warp
            if dwell_fraction > 0.0 and rng.uniform() < dwell_fraction:
                n_dwell = int(round(rng.uniform(*dwell) / dt))
                start = int(rng.integers(int(0.3 * n_samples), int(0.7 * n_samples)))
                po = _dwell_progress(p_orig, dt, start, n_dwell)
                pw = _dwell_progress(p_warp, dt, start, n_dwell)
                longest = max(longest, po.size)
            for p, out in ((po, original), (pw, warped)):
                xy = _recognition_curve(p, goal, bulge)
                if noise > 0.0:
                    xy = xy + rng.normal(0.0, noise, xy.shape)
                out.append(arm.ik(xy))
            labels.append(c)
    if longest > n_samples:
        t = np.arange(longest) * dt
    return RecognitionDataset(t=t, original=original, warped=warped,
                              labels=np.asarray(labels, dtype=np.int64), arm=arm)
