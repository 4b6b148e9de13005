"""Tests of skills.ptp: trapezoidal joint motion (A.17-A.19), minimum jerk and SLERP (A.20-A.37)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from skills.errors import LimitError, NonFiniteError, RotationError, ShapeError, TimeError
from skills.ptp import (
    PoseTrajectory,
    TrapezoidalProfile,
    minimum_jerk,
    minimum_jerk_pose,
    trapezoidal_profile,
    trapezoidal_trajectory,
)
from skills.rotations import (
    compact_axis_angle_from_quaternion,
    quaternion_conjugate,
    quaternion_distance,
    quaternion_multiply,
    random_quaternion,
)
from skills.trajectory import Trajectory

SETTINGS = settings(max_examples=50, deadline=None)
joints = arrays(np.float64, 4, elements=st.floats(-3.0, 3.0))
limits = arrays(np.float64, 4, elements=st.floats(0.1, 5.0))


def central_difference(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    return (y[2:] - y[:-2]) / (t[2:] - t[:-2])[:, None]


# --- trapezoidal profile ------------------------------------------------------------------

@SETTINGS
@given(joints, joints, limits, limits)
@example(np.zeros(4), np.array([5e-324, 1.0, 0.0, 0.0]), np.ones(4), np.ones(4))
def test_trapezoid_hits_goal_within_limits_and_synchronised(q0: np.ndarray, q1: np.ndarray,
                                                           v: np.ndarray, a: np.ndarray) -> None:
    p = trapezoidal_profile(q0, q1, v, a)
    assert isinstance(p, TrapezoidalProfile)
    t = np.linspace(-0.1, p.duration + 0.1, 401)
    tr = p.sample(t)
    assert isinstance(tr, Trajectory)
    assert tr.y.shape == tr.yd.shape == tr.ydd.shape == (401, 4)
    np.testing.assert_allclose(p.sample(np.array([p.duration])).y[0], q1, atol=1e-12)
    np.testing.assert_allclose(p.sample(np.array([0.0])).y[0], q0, atol=0.0)
    assert np.all(np.abs(tr.yd) <= v * (1 + 1e-12))
    assert np.all(np.abs(tr.ydd) <= a * (1 + 1e-12))
    # All joints share the phase times, so every moving joint arrives exactly at T (a joint
    # that moves by a denormal such as 5e-324 rad has a velocity that underflows to 0: that is
    # not motion).
    moving = np.abs(q1 - q0) > 1e-12
    late = p.sample(np.array([p.duration * (1 - 1e-3)]))
    assert np.all(np.abs(late.yd[0, moving]) > 0)
    after = t >= p.duration
    np.testing.assert_allclose(tr.y[after], np.tile(q1, (int(np.sum(after)), 1)), atol=1e-12)
    # At least one limit is active: the profile is not slower than it needs to be.
    if np.any(moving):
        peak_v = np.max(np.abs(p.velocity) / v)
        peak_a = np.max(np.abs(p.acceleration) / a)
        assert max(peak_v, peak_a) == pytest.approx(1.0)


def test_single_joint_matches_thesis_formulas() -> None:
    # (A.17-A.18): tc = v / a, tf = tc + dq / v.
    p = trapezoidal_profile([0.5], [2.5], 0.8, 2.0)
    assert p.t_acc == pytest.approx(0.4)
    assert p.duration == pytest.approx(0.4 + 2.0 / 0.8)
    t = np.linspace(0, p.duration, 1001)
    tr = p.sample(t)
    tc, tf, v, a = 0.4, p.duration, 0.8, 2.0
    ref = np.where(t <= tc, 0.5 + 0.5 * a * t**2,
                   np.where(t < tf - tc, 0.5 + v * (t - tc / 2), 2.5 - 0.5 * a * (tf - t) ** 2))
    np.testing.assert_allclose(tr.y[:, 0], ref, atol=1e-12)


def test_triangular_case_when_there_is_no_room_to_cruise() -> None:
    dq, v, a = 0.5, 2.0, 1.0     # v^2 / a = 4 > dq
    p = trapezoidal_profile([0.0], [-dq], v, a)
    assert p.duration == pytest.approx(2 * np.sqrt(dq / a))
    assert p.t_acc == pytest.approx(p.duration / 2)
    assert abs(p.velocity[0]) == pytest.approx(np.sqrt(a * dq))
    tr = p.sample(np.linspace(0, p.duration, 201))
    assert np.min(tr.yd) == pytest.approx(-np.sqrt(a * dq))
    assert tr.y[-1, 0] == pytest.approx(-dq)


def test_slowest_joint_sets_duration_and_others_scale_down() -> None:
    p = trapezoidal_profile([0.0, 0.0, 0.0], [2.0, 0.5, -1.0], [1.0, 1.0, 1.0], [2.0, 2.0, 2.0])
    assert p.duration == pytest.approx(2.0 / 1.0 + 1.0 / 2.0)
    np.testing.assert_allclose(p.velocity, [1.0, 0.25, -0.5])
    np.testing.assert_allclose(p.acceleration, [2.0, 0.5, -1.0])


def test_joint_with_long_acceleration_phase_stretches_common_profile() -> None:
    # Joint 0 alone: T = 1.01 with tc = 0.01. Joint 1 alone: T = 1.0 but needs tc >= 0.25 at
    # that speed; sharing tc = 0.01 would ask 20 rad/s^2 of it. The common profile slows down.
    p = trapezoidal_profile([0.0, 0.0], [1.0, 0.2], [1.0, 1.0], [100.0, 0.8])
    assert p.duration == pytest.approx(1.25)
    assert abs(p.acceleration[1]) == pytest.approx(0.8)


def test_velocity_and_acceleration_are_derivatives_of_position() -> None:
    p = trapezoidal_profile([0.1, -0.4, 1.0], [1.3, 0.9, -0.2], [0.7, 1.5, 0.9], [1.2, 3.0, 0.5])
    t = np.linspace(0, p.duration, 20001)
    tr = p.sample(t)
    np.testing.assert_allclose(central_difference(t, tr.y), tr.yd[1:-1], atol=1e-3)
    fd_acc = central_difference(t, tr.yd)
    smooth = np.all(np.abs(tr.ydd[2:] - tr.ydd[:-2]) == 0, axis=1)  # away from phase switches
    np.testing.assert_allclose(fd_acc[smooth], tr.ydd[1:-1][smooth], atol=1e-6)


def test_zero_displacement_joint_stays_put() -> None:
    tr = trapezoidal_trajectory([0.3, 1.0], [0.3, 2.0], 1.0, 1.0, 0.01)
    assert np.all(tr.y[:, 0] == 0.3)
    assert np.all(tr.yd[:, 0] == 0.0)
    assert np.all(tr.ydd[:, 0] == 0.0)


def test_no_motion_at_all_gives_zero_duration() -> None:
    p = trapezoidal_profile([1.0, 2.0], [1.0, 2.0], 1.0, 1.0)
    assert p.duration == 0.0
    tr = trapezoidal_trajectory([1.0, 2.0], [1.0, 2.0], 1.0, 1.0, 0.01)
    assert tr.t.tolist() == [0.0]
    assert tr.y.tolist() == [[1.0, 2.0]]


def test_sampled_trajectory_has_constant_step_and_ends_at_goal() -> None:
    tr = trapezoidal_trajectory([0.0, 0.0], [1.0, -0.3], [1.0, 2.0], [2.0, 2.0], 0.004)
    p = trapezoidal_profile([0.0, 0.0], [1.0, -0.3], [1.0, 2.0], [2.0, 2.0])
    assert tr.t[0] == 0.0
    assert tr.t[-1] == p.duration
    steps = np.diff(tr.t)
    np.testing.assert_allclose(steps[:-1], 0.004, rtol=1e-9)
    assert 0.0 < steps[-1] <= 0.004 * (1 + 1e-9)
    np.testing.assert_allclose(tr.y[-1], [1.0, -0.3], atol=1e-12)
    np.testing.assert_allclose(tr.yd[[0, -1]], 0.0, atol=1e-12)


def test_times_outside_the_motion_hold_the_ends_at_rest() -> None:
    p = trapezoidal_profile([0.0], [1.0], 1.0, 1.0)
    tr = p.sample(np.array([-1.0, p.duration + 1.0]))
    np.testing.assert_allclose(tr.y[:, 0], [0.0, 1.0])
    assert np.all(tr.yd == 0.0)
    assert np.all(tr.ydd == 0.0)


def test_sampling_is_vectorised_and_fast() -> None:
    import time

    p = trapezoidal_profile(np.zeros(7), np.linspace(-1, 1, 7), 1.0, 2.0)
    t = np.linspace(0, p.duration, 100_000)
    start = time.perf_counter()
    p.sample(t)
    assert time.perf_counter() - start < 0.5


@pytest.mark.parametrize("kwargs, error, match", [
    ({"v_max": -1.0}, LimitError, r"v_max > 0 for every joint, got -1.0 for joint 0"),
    ({"a_max": [1.0, 0.0]}, LimitError, r"a_max > 0 for every joint, got 0.0 for joint 1"),
    ({"a_max": [1.0, 1.0, 1.0]}, ShapeError, r"a_max with shape \(2\)"),
    ({"v_max": np.nan}, NonFiniteError, r"finite values in v_max"),
    ({"q_goal": [1.0]}, ShapeError, r"q_goal with shape \(2\)"),
    ({"q_start": [0.0, np.inf]}, NonFiniteError, r"q_start"),
])
def test_trapezoid_bad_inputs(kwargs: dict[str, object], error: type, match: str) -> None:
    args: dict[str, object] = {"q_start": [0.0, 0.0], "q_goal": [1.0, 1.0], "v_max": 1.0,
                               "a_max": 1.0}
    args.update(kwargs)
    with pytest.raises(error, match=match):
        trapezoidal_profile(**args)  # type: ignore[arg-type]


def test_trapezoid_bad_dt_and_times() -> None:
    with pytest.raises(TimeError, match="dt > 0"):
        trapezoidal_trajectory([0.0], [1.0], 1.0, 1.0, 0.0)
    with pytest.raises(TimeError, match="strictly increasing"):
        trapezoidal_profile([0.0], [1.0], 1.0, 1.0).sample(np.array([0.0, 0.5, 0.5]))


# --- minimum jerk -------------------------------------------------------------------------

@SETTINGS
@given(arrays(np.float64, 3, elements=st.floats(-2, 2)),
       arrays(np.float64, 3, elements=st.floats(-2, 2)), st.floats(0.1, 10.0))
def test_minimum_jerk_ends_at_rest_and_peak_speed(y0: np.ndarray, y1: np.ndarray,
                                                  T: float) -> None:
    tr = minimum_jerk(y0, y1, T, np.array([0.0, T / 2, T]))
    np.testing.assert_allclose(tr.y[[0, 2]], [y0, y1], atol=1e-12)
    np.testing.assert_allclose(tr.yd[[0, 2]], 0.0, atol=1e-12)
    np.testing.assert_allclose(tr.ydd[[0, 2]], 0.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(tr.yd[1]), 1.875 * np.linalg.norm(y1 - y0) / T,
                               rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(tr.y[1], 0.5 * (y0 + y1), atol=1e-12)


def test_minimum_jerk_matches_polynomial_coefficients_and_derivatives() -> None:
    y0, y1, T = np.array([0.1, -1.0]), np.array([0.6, 2.0]), 1.7
    t = np.linspace(0, T, 4001)
    tr = minimum_jerk(y0, y1, T, t)
    dy = y1 - y0
    a4, a5, a6 = 10 * dy / T**3, -15 * dy / T**4, 6 * dy / T**5          # (A.25-A.27)
    ref = y0 + np.outer(t**3, a4) + np.outer(t**4, a5) + np.outer(t**5, a6)   # (A.21)
    np.testing.assert_allclose(tr.y, ref, atol=1e-12)
    np.testing.assert_allclose(central_difference(t, tr.y), tr.yd[1:-1], atol=1e-5)
    np.testing.assert_allclose(central_difference(t, tr.yd), tr.ydd[1:-1], atol=1e-4)


def test_minimum_jerk_bad_inputs() -> None:
    with pytest.raises(TimeError, match="duration > 0"):
        minimum_jerk([0.0], [1.0], 0.0, [0.0, 1.0])
    with pytest.raises(ShapeError, match=r"y_goal with shape \(1\)"):
        minimum_jerk([0.0], [1.0, 2.0], 1.0, [0.0, 1.0])
    with pytest.raises(TimeError, match="strictly increasing"):
        minimum_jerk([0.0], [1.0], 1.0, [1.0, 0.0])


# --- minimum-jerk pose with SLERP ---------------------------------------------------------

def random_pose(rng: np.random.Generator) -> np.ndarray:
    return np.concatenate([rng.normal(size=3), random_quaternion(rng)])


@pytest.mark.parametrize("seed", range(8))
def test_minimum_jerk_pose_is_consistent(seed: int) -> None:
    rng = np.random.default_rng(seed)
    p0, p1, T = random_pose(rng), random_pose(rng), float(rng.uniform(0.5, 3.0))
    t = np.linspace(0, T, 20001)
    m = minimum_jerk_pose(p0, p1, T, t)
    assert isinstance(m, PoseTrajectory)
    assert m.pose.shape == (20001, 7)
    np.testing.assert_allclose(m.pose[0], p0, atol=1e-14)
    np.testing.assert_allclose(m.pose[-1, :3], p1[:3], atol=1e-12)
    assert quaternion_distance(m.pose[-1, 3:], p1[3:]) < 1e-7
    np.testing.assert_allclose(np.linalg.norm(m.pose[:, 3:], axis=1), 1.0, atol=1e-14)
    for field in (m.velocity, m.acceleration, m.angular_velocity, m.angular_acceleration):
        np.testing.assert_allclose(field[[0, -1]], 0.0, atol=1e-12)
    # Derivatives by finite differences.
    np.testing.assert_allclose(central_difference(t, m.pose[:, :3]), m.velocity[1:-1], atol=1e-5)
    np.testing.assert_allclose(central_difference(t, m.velocity), m.acceleration[1:-1], atol=1e-4)
    q = m.pose[:, 3:]
    rel = quaternion_multiply(q[2:], quaternion_conjugate(q[:-2]))
    omega_fd = compact_axis_angle_from_quaternion(rel) / (t[2:] - t[:-2])[:, None]
    np.testing.assert_allclose(omega_fd, m.angular_velocity[1:-1], atol=1e-5)
    np.testing.assert_allclose(central_difference(t, m.angular_velocity),
                               m.angular_acceleration[1:-1], atol=1e-4)
    # Peak angular speed follows the same polynomial: 1.875 * angle / T.
    w_mid = minimum_jerk_pose(p0, p1, T, np.array([T / 2])).angular_velocity[0]
    assert np.linalg.norm(w_mid) == pytest.approx(
        1.875 * quaternion_distance(p0[3:], p1[3:]) / T, rel=1e-9)


def test_minimum_jerk_pose_takes_shortest_rotation() -> None:
    p0 = np.array([0, 0, 0, 1.0, 0, 0, 0])
    p1 = np.array([0, 0, 0, -np.cos(0.25), -np.sin(0.25), 0, 0])   # 0.5 rad about x, sign flipped
    m = minimum_jerk_pose(p0, p1, 1.0, np.linspace(0, 1, 11))
    np.testing.assert_allclose(np.linalg.norm(
        compact_axis_angle_from_quaternion(m.pose[-1, 3:])), 0.5, atol=1e-14)
    assert np.all(m.angular_velocity[1:-1, 0] > 0.0)


def test_minimum_jerk_pose_bad_inputs() -> None:
    ok = [0, 0, 0, 1.0, 0, 0, 0]
    with pytest.raises(ShapeError, match=r"start_pose with shape \(7,\)"):
        minimum_jerk_pose([0, 0, 0, 1.0, 0, 0], ok, 1.0, [0.0, 1.0])
    with pytest.raises(RotationError, match=r"goal_pose\[3:\]"):
        minimum_jerk_pose(ok, [0, 0, 0, 1.0, 1.0, 0, 0], 1.0, [0.0, 1.0])
    with pytest.raises(TimeError, match="duration > 0"):
        minimum_jerk_pose(ok, ok, -1.0, [0.0, 1.0])
    nearly = minimum_jerk_pose(ok, [0, 0, 0, 1.00001, 0, 0, 0], 1.0, [0.0, 1.0])
    assert nearly.pose[-1, 3] == 1.0
