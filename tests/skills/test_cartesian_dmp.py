from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from skills.basis import RBFBasis
from skills.cartesian_dmp import CartesianDMP
from skills.dmp import DMP
from skills.errors import NonFiniteError, ShapeError, SkillsError, TimeError, TooFewSamplesError
from skills.rotations import quaternion_distance, random_quaternion, slerp

SETTINGS = settings(max_examples=50, deadline=None)


def minimum_jerk(s: np.ndarray) -> np.ndarray:
    return 10 * s**3 - 15 * s**4 + 6 * s**5


def pose_demo(angle: float = 2.5, q0: np.ndarray | None = None, q1: np.ndarray | None = None,
              n: int = 1001) -> tuple[np.ndarray, np.ndarray]:
    """Minimum-jerk position plus minimum-jerk-timed SLERP (default 2.5 rad about z), 1 s."""
    t = np.linspace(0.0, 1.0, n)
    s = minimum_jerk(t)
    p0, p1 = np.array([0.3, -0.2, 0.5]), np.array([0.9, 0.4, 0.1])
    if q0 is None or q1 is None:
        q0 = np.array([1.0, 0.0, 0.0, 0.0])
        q1 = np.array([np.cos(angle / 2), 0.0, 0.0, np.sin(angle / 2)])
    return t, np.hstack([p0 + (p1 - p0) * s[:, None], slerp(q0, q1, s)])


def random_cartesian_dmp(rng: np.random.Generator, n_weights: int = 10, tau: float = 1.0
                         ) -> CartesianDMP:
    start = np.concatenate([rng.normal(size=3), random_quaternion(rng)])
    goal = np.concatenate([rng.normal(size=3), random_quaternion(rng)])
    return CartesianDMP(100.0 * rng.normal(size=(n_weights, 6)), start, goal, tau)


def angles(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    return quaternion_distance(p[:, 3:], q[:, 3:])


@pytest.mark.parametrize(("n_weights", "mean_bound"), [(20, 2e-4), (50, 2e-5)])
def test_reproduces_pose_demo(n_weights: int, mean_bound: float) -> None:
    t, poses = pose_demo()
    dmp = CartesianDMP.fit(t, poses, n_weights)
    t_out, out = dmp.rollout(0.001)
    np.testing.assert_allclose(t_out, t, atol=1e-12)
    assert angles(out, poses).mean() <= mean_bound  # movement_primitives: 2.8e-3 rad
    assert np.sqrt(np.mean(np.sum((out[:, :3] - poses[:, :3]) ** 2, axis=1))) <= 1e-4
    np.testing.assert_allclose(np.linalg.norm(out[:, 3:], axis=1), 1.0, atol=1e-14)


def test_reproduces_general_rotation() -> None:
    rng = np.random.default_rng(0)
    t, poses = pose_demo(q0=random_quaternion(rng), q1=random_quaternion(rng))
    # An extra wobble about a tilted axis so that the angular velocity axis is not constant.
    wobble = np.stack([np.cos(0.2 * np.sin(np.pi * t) ** 2), 0.6 * np.sin(
        0.2 * np.sin(np.pi * t) ** 2), 0.8 * np.sin(0.2 * np.sin(np.pi * t) ** 2),
        np.zeros_like(t)], axis=1)
    w0, v0 = wobble[:, :1], wobble[:, 1:]
    q = poses[:, 3:]
    poses[:, 3:] = np.hstack([w0 * q[:, :1] - np.sum(v0 * q[:, 1:], 1, keepdims=True),
                              w0 * q[:, 1:] + q[:, :1] * v0 + np.cross(v0, q[:, 1:])])
    dmp = CartesianDMP.fit(t, poses, 30)
    assert angles(dmp.rollout(0.001)[1], poses).mean() <= 1e-4


def test_position_part_equals_joint_dmp() -> None:
    t, poses = pose_demo()
    dmp = CartesianDMP.fit(t, poses, 20)
    joint = DMP.fit(t, poses[:, :3], 20)
    np.testing.assert_allclose(dmp.weights_[:, :3], joint.weights_, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(dmp.rollout(0.002)[1][:, :3], joint.rollout(0.002)[1],
                               atol=1e-12)


@pytest.mark.parametrize("flip", ["every_second", "mid", "first", "all"])
def test_sign_flips_in_the_demo_change_nothing(flip: str) -> None:
    t, poses = pose_demo()
    flipped = poses.copy()
    rows = {"every_second": slice(None, None, 2), "mid": slice(500, None),
            "first": slice(0, 1), "all": slice(None)}[flip]
    flipped[rows, 3:] *= -1.0
    a = CartesianDMP.fit(t, poses, 20)
    b = CartesianDMP.fit(t, flipped, 20)
    np.testing.assert_allclose(b.weights_, a.weights_, rtol=1e-12, atol=1e-9)
    assert np.max(angles(a.rollout()[1], b.rollout()[1])) <= 1e-12


def reference_orientation(dmp: CartesianDMP, t: np.ndarray) -> np.ndarray:
    """Quaternion DMP as a plain 7-state ODE (eta, q) solved by an adaptive solver."""
    basis = RBFBasis(dmp.n_weights, dmp.alpha_x)
    g = dmp.goal_[3:]
    az, bz, tau = dmp.alpha_z, dmp.beta_z, dmp.duration_

    def mul(p: np.ndarray, q: np.ndarray) -> np.ndarray:
        return np.r_[p[0] * q[0] - p[1:] @ q[1:], p[0] * q[1:] + q[0] * p[1:] + np.cross(p[1:],
                                                                                        q[1:])]

    def rhs(time: float, s: np.ndarray) -> np.ndarray:
        eta, q = s[:3], s[3:] / np.linalg.norm(s[3:])
        r = mul(g, q * [1, -1, -1, -1])
        r = r if r[0] >= 0 else -r
        nv = np.linalg.norm(r[1:])
        err = 2 * np.arctan2(nv, r[0]) * r[1:] / nv if nv > 0 else np.zeros(3)
        f = basis.row(np.exp(-dmp.alpha_x * time / tau)) @ dmp.weights_[:, 3:]
        return np.r_[(az * (bz * err - eta) + f) / tau, 0.5 * mul(np.r_[0.0, eta], q) / tau]

    sol = solve_ivp(rhs, (0.0, t[-1]), np.r_[0.0, 0.0, 0.0, dmp.start_[3:]], t_eval=t,
                    method="DOP853", rtol=1e-11, atol=1e-12)
    q = sol.y[3:].T
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def test_orientation_matches_reference_ode_solution() -> None:
    dmp = random_cartesian_dmp(np.random.default_rng(1))
    t, out = dmp.rollout(0.001)
    ref = reference_orientation(dmp, t[::10])
    assert np.max(quaternion_distance(out[::10, 3:], ref)) <= 1e-8


def test_orientation_integrator_is_fourth_order() -> None:
    dmp = random_cartesian_dmp(np.random.default_rng(2))
    fine = dmp.rollout(0.00025)[1]
    err = [np.max(angles(dmp.rollout(dt)[1], fine[::k])) for dt, k in ((0.01, 40), (0.005, 20))]
    assert err[0] / err[1] >= 12.0


def test_zero_weights_rotate_about_a_fixed_axis_like_the_linear_attractor() -> None:
    axis = np.array([1.0, -2.0, 0.5]) / np.linalg.norm([1.0, -2.0, 0.5])
    theta0 = 2.0
    goal = np.r_[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
    start = np.r_[1.0, 2.0, 3.0, np.cos(theta0 / 2), np.sin(theta0 / 2) * axis]
    dmp = CartesianDMP(np.zeros((5, 6)), start, goal, 1.5)
    t, out = dmp.rollout(0.001)
    u = t / 1.5
    expected = theta0 * (1 + 24 * u) * np.exp(-24 * u)  # double pole at -24 (az=48, bz=12)
    np.testing.assert_allclose(quaternion_distance(out[:, 3:], goal[3:]), expected, atol=1e-9)
    assert quaternion_distance(out[-1, 3:], goal[3:]) < 1e-4


def test_goal_reached_and_converges_when_run_longer() -> None:
    t, poses = pose_demo()
    dmp = CartesianDMP.fit(t, poses, 20)
    _, out = dmp.rollout(0.001)
    assert quaternion_distance(out[-1, 3:], dmp.goal_[3:]) <= 1e-4
    _, long = dmp.rollout(0.002, run_time=8.0)
    assert quaternion_distance(long[-1, 3:], dmp.goal_[3:]) <= 1e-6
    np.testing.assert_allclose(long[-1, :3], dmp.goal_[:3], atol=1e-6)


@SETTINGS
@given(st.integers(0, 10**6))
def test_rollout_quaternions_are_unit_and_continuous(seed: int) -> None:
    dmp = random_cartesian_dmp(np.random.default_rng(seed))
    _, out = dmp.rollout(0.01)
    q = out[:, 3:]
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-14)
    assert np.all(np.sum(q[1:] * q[:-1], axis=1) > 0.0)
    np.testing.assert_array_equal(out[0], dmp.start_)


@SETTINGS
@given(st.integers(0, 10**6))
def test_retarget(seed: int) -> None:
    rng = np.random.default_rng(seed)
    t, poses = pose_demo(n=201)
    dmp = CartesianDMP.fit(t, poses, 15)
    start = np.r_[rng.normal(size=3), random_quaternion(rng)]
    goal = np.r_[rng.normal(size=3), random_quaternion(rng)]
    new = dmp.retarget(start=start, goal=goal)
    _, out = new.rollout(0.005, run_time=8.0)
    np.testing.assert_allclose(out[0], start, atol=1e-15)
    assert quaternion_distance(out[-1, 3:], goal[3:]) <= 1e-5
    np.testing.assert_allclose(out[-1, :3], goal[:3], atol=1e-5)
    _, slow = dmp.retarget(duration=2.0).rollout(0.01)
    np.testing.assert_allclose(slow, dmp.rollout(0.005)[1], atol=1e-12)


@SETTINGS
@given(st.integers(0, 10**6))
def test_to_dict_round_trip_is_exact(seed: int) -> None:
    rng = np.random.default_rng(seed)
    dmp = random_cartesian_dmp(rng, n_weights=4, tau=float(rng.uniform(0.1, 3.0)))
    d = json.loads(json.dumps(dmp.to_dict()))
    assert d["kind"] == "cartesian_dmp"
    back = CartesianDMP.from_dict(d)
    np.testing.assert_array_equal(back.weights_, dmp.weights_)
    np.testing.assert_array_equal(back.start_, dmp.start_)
    np.testing.assert_array_equal(back.goal_, dmp.goal_)
    assert back.to_dict() == dmp.to_dict()


def test_amplitude_scaling_applies_to_position_only() -> None:
    t, poses = pose_demo(n=501)
    a = CartesianDMP.fit(t, poses, 20, scaling="amplitude")
    n = CartesianDMP.fit(t, poses, 20)
    np.testing.assert_allclose(a.weights_[:, 3:], n.weights_[:, 3:])
    np.testing.assert_allclose(a.rollout(0.002)[1], n.rollout(0.002)[1], atol=1e-8)
    closed = poses.copy()
    closed[:, 0] = np.sin(np.pi * t) ** 2
    with pytest.raises(SkillsError, match="scaling='none'"):
        CartesianDMP.fit(t, closed, 20, scaling="amplitude")


def test_bad_input() -> None:
    t, poses = pose_demo(n=101)
    with pytest.raises(ShapeError):
        CartesianDMP.fit(t, poses[:, :6])
    bad = poses.copy()
    bad[3, 4] = np.nan
    with pytest.raises(NonFiniteError):
        CartesianDMP.fit(t, bad)
    bad = poses.copy()
    bad[3, 3:] *= 2.0
    with pytest.raises(SkillsError, match="unit quaternion"):
        CartesianDMP.fit(t, bad)
    with pytest.raises(TimeError):
        CartesianDMP.fit(t[::-1], poses)
    with pytest.raises(TooFewSamplesError):
        CartesianDMP.fit(t[:10], poses[:10], 20)
    dmp = CartesianDMP.fit(t, poses, 10)
    with pytest.raises(TimeError):
        dmp.rollout(0.0)
    with pytest.raises(ShapeError):
        dmp.retarget(goal=np.zeros(6))
    with pytest.raises(SkillsError):
        dmp.retarget(goal=np.zeros(7))  # zero quaternion
    with pytest.raises(ShapeError):
        CartesianDMP(np.zeros((3, 5)), poses[0], poses[-1], 1.0)
    with pytest.raises(SkillsError, match="kind 'cartesian_dmp'"):
        CartesianDMP.from_dict(DMP(np.zeros((2, 1)), [0.0], [1.0], 1.0).to_dict())


def test_non_uniform_sampling_fit() -> None:
    rng = np.random.default_rng(4)
    t_dense, poses_dense = pose_demo(n=4001)
    keep = np.sort(np.r_[0, 4000, rng.choice(np.arange(1, 4000), 800, replace=False)])
    dmp = CartesianDMP.fit(t_dense[keep], poses_dense[keep], 20)
    _, out = dmp.rollout(0.001)
    assert angles(out, poses_dense[::4]).mean() <= 5e-4
