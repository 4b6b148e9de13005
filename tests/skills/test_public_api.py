"""The public API promised in issue 2, exercised exactly as written there."""

from __future__ import annotations

import numpy as np

from skills import ALDMP, DMP, CartesianDMP, SkillFamily
from skills.ptp import minimum_jerk


def _reach(goal: np.ndarray, duration: float) -> tuple[np.ndarray, np.ndarray]:
    t = np.linspace(0.0, duration, 400)
    y = minimum_jerk(np.zeros(2), goal, duration, t).y
    y[:, 1] += 0.05 * np.sin(np.pi * y[:, 0] / goal[0])     # an arched path
    return t, y


def test_issue_api_snippet_runs_and_reaches_the_goal() -> None:
    t, y = _reach(np.array([0.5, 0.1]), 1.5)
    dmp = DMP.fit(t, y, n_weights=20)
    t2, y2 = dmp.rollout(dt=0.001)
    assert dmp.weights_.shape == (20, 2)
    assert np.allclose(y2[-1], y[-1], atol=2e-3) and np.isclose(t2[-1], t[-1])

    al = ALDMP.fit(t, y, n_weights=20, n_speed_weights=20)
    t3, y3 = al.rollout(dt=0.001)
    s, ys = al.path(n_samples=200)
    assert s.shape == (200,) and ys.shape == (200, 2)
    assert np.isclose(s[-1], al.length_) and al.weights_.shape == (20, 2)
    assert np.allclose(y3[-1], y[-1], atol=2e-3)
    ctrl = al.to_dmp(dt=0.001)
    assert isinstance(ctrl, DMP)

    goals = [np.array([0.5, gy]) for gy in (-0.1, 0.0, 0.1)] + [np.array([0.6, 0.0])]
    demos = [_reach(g, d) for g, d in zip(goals, (1.2, 1.5, 1.8, 1.4), strict=True)]
    Q = np.array([[g[1], g[0]] for g in goals])
    fam = SkillFamily.fit(demos=demos, queries=Q, kind="aldmp")
    prim = fam.generalize(Q.mean(axis=0))
    assert isinstance(prim, ALDMP | DMP)
    assert CartesianDMP.__name__ == "CartesianDMP"
