"""Initial guesses of the layout programme: the thesis's guess (4.2) and multi-start samples.

:func:`start_points` draws the K start points of a multi-start; the serial solve
(:func:`sim.layout.optimise.optimise`) and the parallel one (:mod:`sim.layout.multistart`) both
call it, so the same seed gives the same points and the same best start.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from skills.rotations import pose_from_transform, transform_from_pose

from .nlp import pack
from .problem import LayoutProblem

FloatArray = NDArray[np.float64]


def _clip(x: FloatArray, bounds: FloatArray) -> FloatArray:
    return np.clip(x, bounds[0], bounds[1])


def _unwrap_mean(angles: FloatArray) -> FloatArray:
    """Mean of Euler angles over axis 0 after unwrapping each onto the first sample's branch."""
    ref = angles[:1]
    return np.mean(ref + np.angle(np.exp(1j * (angles - ref))), axis=0)


def thesis_guess(problem: LayoutProblem) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The initial guess of thesis 4.2.

    Workpieces start at their initial (default: desired) pose, theta_ij = 0 (or the middle of
    its bounds when 0 is outside them), and base i at the average position and Euler angles of
    B0,ij = W_j A_ij D(theta_ij) C_i^-1 T0^-1 over the workpieces j, i.e. (3.9) rearranged
    with the top plate in its neutral pose T0; an explicit ``base_guess`` wins. Everything is
    clipped into its bounds (3.19)-(3.21).

    Returns
    -------
    bases : ndarray, shape (N, 6)
    workpieces : ndarray, shape (M, 6)
    theta : ndarray, shape (M, N)
    """
    M, N = problem.n_workpieces, problem.n_hexapods
    workpieces = np.array([w.desired_pose if w.initial_pose is None else w.initial_pose
                           for w in problem.workpieces])
    workpieces = np.array([_clip(workpieces[j], w.pose_bounds)
                           for j, w in enumerate(problem.workpieces)])
    theta = np.zeros((M, N))
    for j, w in enumerate(problem.workpieces):
        for i in range(N):
            lo, hi = w.theta_bounds if w.anchors[i].conical else (0.0, 0.0)
            theta[j, i] = 0.0 if lo <= 0.0 <= hi else 0.5 * (lo + hi)
    bases = np.empty((N, 6))
    for i, h in enumerate(problem.hexapods):
        if h.base_guess is not None:
            bases[i] = _clip(h.base_guess, h.base_bounds)
            continue
        C = transform_from_pose(h.geometry.centering)
        T0inv = np.eye(4)
        T0inv[2, 3] = -h.geometry.neutral_height
        implied = []
        for j, w in enumerate(problem.workpieces):
            c, s = np.cos(theta[j, i]), np.sin(theta[j, i])
            D = np.eye(4)
            D[:2, :2] = [[c, -s], [s, c]]
            B = transform_from_pose(workpieces[j]) @ transform_from_pose(w.anchors[i].pose) \
                @ D @ np.linalg.inv(C) @ T0inv
            implied.append(pose_from_transform(B))
        p = np.array(implied)
        bases[i] = _clip(np.concatenate([p[:, :3].mean(axis=0), _unwrap_mean(p[:, 3:])]),
                         h.base_bounds)
    return bases, workpieces, theta


def perturbed_start(problem: LayoutProblem, guess: tuple[FloatArray, FloatArray, FloatArray],
                    rng: np.random.Generator, position_scale: float = 0.05,
                    angle_scale: float = 0.2) -> tuple[FloatArray, FloatArray, FloatArray]:
    """A multi-start sample: the guess with Gaussian noise on every free coordinate.

    Positions get sigma = ``position_scale`` (m), Euler angles ``angle_scale`` (rad); each
    free conical theta_ij is drawn uniformly from its bounds (its basins are periodic).
    Locked DoFs stay locked; everything is clipped into its bounds.
    """
    bases, workpieces, theta = (a.copy() for a in guess)
    sigma = np.array([position_scale] * 3 + [angle_scale] * 3)
    for i, h in enumerate(problem.hexapods):
        bases[i] = _clip(bases[i] + sigma * rng.standard_normal(6), h.base_bounds)
    for j, w in enumerate(problem.workpieces):
        workpieces[j] = _clip(workpieces[j] + sigma * rng.standard_normal(6), w.pose_bounds)
        for i in range(problem.n_hexapods):
            if w.anchors[i].conical:
                lo, hi = (max(b, -np.pi) if k == 0 else min(b, np.pi)
                          for k, b in enumerate(w.theta_bounds))
                theta[j, i] = rng.uniform(lo, hi) if hi > lo else lo
    return bases, workpieces, theta


def start_points(problem: LayoutProblem, starts: int, seed: int | None = None
                 ) -> list[FloatArray]:
    """The K start points of a multi-start, as programme vectors x (:func:`sim.layout.nlp.pack`).

    Start 0 is :func:`thesis_guess` (4.2); starts 1..K-1 are :func:`perturbed_start` samples
    drawn, in order, from one ``numpy.random.default_rng(seed)``.

    Parameters
    ----------
    problem : LayoutProblem
    starts : int
        K >= 1.
    seed : int, optional
        Seed of the rng (default ``problem.seed``).

    Returns
    -------
    list of ndarray, each shape (6 (N + M) + M N,)

    Raises
    ------
    ValueError
        When ``starts < 1``.
    """
    if starts < 1:
        raise ValueError(f"Expected starts >= 1, got {starts}")
    rng = np.random.default_rng(problem.seed if seed is None else seed)
    guess = thesis_guess(problem)
    return [pack(*(guess if k == 0 else perturbed_start(problem, guess, rng)))
            for k in range(starts)]
