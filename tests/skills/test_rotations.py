"""Tests of skills.rotations / skills.quaternions against independent textbook formulas."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation

from skills.errors import NonFiniteError, RotationError, ShapeError
from skills.rotations import (
    check_matrix,
    check_quaternion,
    compact_axis_angle_from_matrix,
    compact_axis_angle_from_quaternion,
    euler_xyz_from_matrix,
    make_quaternions_continuous,
    matrix_from_compact_axis_angle,
    matrix_from_euler_xyz,
    matrix_from_quaternion,
    pick_closest_quaternion,
    pose_from_transform,
    quaternion_conjugate,
    quaternion_distance,
    quaternion_from_compact_axis_angle,
    quaternion_from_matrix,
    quaternion_multiply,
    random_matrix,
    random_quaternion,
    rotation_distance,
    slerp,
    slerp_angular_velocity,
    transform_from_pose,
)

SETTINGS = settings(max_examples=50, deadline=None)
angles = st.floats(-np.pi, np.pi, allow_nan=False)
euler = st.tuples(angles, st.floats(-np.pi / 2, np.pi / 2), angles).map(np.array)
quat = arrays(np.float64, 4, elements=st.floats(-1.0, 1.0)).filter(
    lambda q: np.linalg.norm(q) > 0.1).map(lambda q: q / np.linalg.norm(q))


def rx(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def ry(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def scipy_wxyz(R: np.ndarray) -> np.ndarray:
    """Reference quaternion from scipy (scalar last there), canonical w >= 0."""
    q = Rotation.from_matrix(R).as_quat()[..., [3, 0, 1, 2]]
    return np.where(q[..., :1] < 0, -q, q)


def near_half_turns(rng: np.random.Generator, n: int) -> np.ndarray:
    """Rotations by pi - eps about random axes (w ~ 0), eps down to 0."""
    axis = rng.standard_normal((n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    eps = np.concatenate([[0.0], 10.0 ** -rng.uniform(0, 15, n - 1)])
    return axis * (np.pi - eps)[:, None]


# --- Euler angles (A.4, A.6-A.11) ---------------------------------------------------------

@SETTINGS
@given(euler)
def test_matrix_from_euler_matches_product_of_elemental_rotations(e: np.ndarray) -> None:
    np.testing.assert_allclose(matrix_from_euler_xyz(e), rx(e[0]) @ ry(e[1]) @ rz(e[2]),
                               atol=1e-14)


def test_matrix_from_euler_matches_scipy_intrinsic_xyz() -> None:
    e = np.random.default_rng(1).uniform(-np.pi, np.pi, (500, 3))
    np.testing.assert_allclose(matrix_from_euler_xyz(e),
                               Rotation.from_euler("XYZ", e).as_matrix(), atol=1e-14)


@SETTINGS
@given(euler)
def test_euler_matrix_euler_round_trip(e: np.ndarray) -> None:
    R = matrix_from_euler_xyz(e)
    e2 = euler_xyz_from_matrix(R)
    np.testing.assert_allclose(matrix_from_euler_xyz(e2), R, atol=1e-12)
    if abs(abs(e[1]) - np.pi / 2) > 1e-3 and np.all(np.abs(e[[0, 2]]) < np.pi - 1e-9):
        np.testing.assert_allclose(e2, e, atol=1e-9)


def test_euler_round_trip_of_random_matrices_is_vectorised() -> None:
    R = random_matrix(np.random.default_rng(2), 2000)
    e = euler_xyz_from_matrix(R)
    assert e.shape == (2000, 3)
    assert np.all(np.abs(e[:, 1]) <= np.pi / 2)
    np.testing.assert_allclose(matrix_from_euler_xyz(e), R, atol=1e-13)


@pytest.mark.parametrize("beta", [np.pi / 2, -np.pi / 2])
@pytest.mark.parametrize("alpha, gamma", [(0.3, 0.0), (-2.0, 0.7), (3.0, -3.0), (0.0, 1.2)])
def test_gimbal_lock_fixes_gamma_to_zero_and_reproduces_matrix(beta: float, alpha: float,
                                                               gamma: float) -> None:
    R = rx(alpha) @ ry(beta) @ rz(gamma)
    R[0, 2] = np.sign(beta)  # exactly r13 = +-1, other entries of that row/column exactly 0
    R[0, :2] = R[1:, 2] = 0.0
    e = euler_xyz_from_matrix(R)
    assert e[2] == 0.0
    assert e[1] == pytest.approx(beta)
    np.testing.assert_allclose(matrix_from_euler_xyz(e), R, atol=1e-14)


def test_near_gimbal_lock_still_reproduces_matrix() -> None:
    rng = np.random.default_rng(3)
    n = 500
    e = np.column_stack([rng.uniform(-np.pi, np.pi, n),
                         np.pi / 2 - 10.0 ** -rng.uniform(3, 16, n) * rng.choice([-1, 1], n),
                         rng.uniform(-np.pi, np.pi, n)])
    e[::2, 1] *= -1
    R = matrix_from_euler_xyz(e)
    np.testing.assert_allclose(matrix_from_euler_xyz(euler_xyz_from_matrix(R)), R, atol=1e-13)


# --- quaternions from matrices (Shepperd, A.13-A.15) --------------------------------------

def test_shepperd_matches_scipy_on_random_rotations() -> None:
    R = random_matrix(np.random.default_rng(4), 2000)
    q = quaternion_from_matrix(R)
    assert np.all(q[:, 0] >= 0.0)
    np.testing.assert_allclose(q, scipy_wxyz(R), atol=1e-14)


def test_shepperd_is_accurate_near_half_turns_where_w_vanishes() -> None:
    a = near_half_turns(np.random.default_rng(5), 500)
    R = Rotation.from_rotvec(a).as_matrix()
    q = quaternion_from_matrix(R)
    ref = scipy_wxyz(R)
    # At w ~ 1e-16 the sign of q is arbitrary: compare orientations, then components.
    np.testing.assert_allclose(np.abs(np.sum(q * ref, axis=1)), 1.0, atol=1e-14)
    np.testing.assert_allclose(matrix_from_quaternion(q), R, atol=1e-14)
    assert np.all(q[:, 0] >= 0.0)


def test_textbook_formula_agrees_where_it_is_defined() -> None:
    R = random_matrix(np.random.default_rng(6), 200)
    tr = np.trace(R, axis1=1, axis2=2)
    R = R[tr > 0.0]
    v = 0.5 * np.sqrt(1.0 + np.trace(R, axis1=1, axis2=2))               # (A.14)
    u = np.column_stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0],
                         R[:, 1, 0] - R[:, 0, 1]]) / (4.0 * v[:, None])  # (A.15)
    np.testing.assert_allclose(quaternion_from_matrix(R), np.column_stack([v, u]), atol=1e-14)


@SETTINGS
@given(quat)
def test_quaternion_matrix_round_trip(q: np.ndarray) -> None:
    q2 = quaternion_from_matrix(matrix_from_quaternion(q))
    assert q2[0] >= 0.0
    if abs(q[0]) > 1e-9:
        np.testing.assert_allclose(q2, q if q[0] >= 0 else -q, atol=1e-12)
    else:  # a half turn: q and -q both have w = 0
        assert abs(q2 @ q) == pytest.approx(1.0, abs=1e-12)


@SETTINGS
@given(quat, quat)
def test_product_of_quaternions_is_product_of_matrices(p: np.ndarray, q: np.ndarray) -> None:
    np.testing.assert_allclose(matrix_from_quaternion(quaternion_multiply(p, q)),
                               matrix_from_quaternion(p) @ matrix_from_quaternion(q), atol=1e-12)
    np.testing.assert_allclose(matrix_from_quaternion(quaternion_conjugate(q)),
                               matrix_from_quaternion(q).T, atol=1e-12)


# --- rotation log / exp (A.16) ------------------------------------------------------------

def test_log_matches_scipy_rotvec_and_exp_inverts_it() -> None:
    R = random_matrix(np.random.default_rng(7), 2000)
    a = compact_axis_angle_from_matrix(R)
    np.testing.assert_allclose(a, Rotation.from_matrix(R).as_rotvec(), atol=1e-13)
    np.testing.assert_allclose(matrix_from_compact_axis_angle(a), R, atol=1e-13)


def test_log_at_and_near_pi() -> None:
    a = near_half_turns(np.random.default_rng(8), 500)
    R = matrix_from_compact_axis_angle(a)
    np.testing.assert_allclose(R, Rotation.from_rotvec(a).as_matrix(), atol=1e-14)
    log = compact_axis_angle_from_matrix(R)
    np.testing.assert_allclose(np.linalg.norm(log, axis=1), np.linalg.norm(a, axis=1),
                               atol=1e-14)
    np.testing.assert_allclose(matrix_from_compact_axis_angle(log), R, atol=1e-13)
    # Away from the exact half turn the axis sign is the true one.
    far = np.pi - np.linalg.norm(a, axis=1) > 1e-6
    np.testing.assert_allclose(log[far], a[far], atol=1e-12)


@pytest.mark.parametrize("axis", [[1, 0, 0], [0, -1, 0], [0, 0, 1], [1, 2, 0], [1, -3, 2],
                                  [-0.2, 0.1, -0.9]])
def test_log_of_exact_half_turn_has_deterministic_sign(axis: list[float]) -> None:
    n = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    R = 2.0 * np.outer(n, n) - np.eye(3)  # rotation by pi about n, exactly symmetric
    for M in (R, R.T.copy()):
        log = compact_axis_angle_from_matrix(M)
        assert np.linalg.norm(log) == pytest.approx(np.pi)
        assert log[np.argmax(np.abs(log))] > 0.0
        np.testing.assert_allclose(matrix_from_compact_axis_angle(log), R, atol=1e-14)


@pytest.mark.parametrize("theta", [0.0, 1e-300, 1e-20, 1e-12, 1e-8, 1e-5, 1e-3])
def test_log_and_exp_are_stable_for_small_angles(theta: float) -> None:
    a = theta * np.array([0.6, -0.8, 0.0])
    R = matrix_from_compact_axis_angle(a)
    assert np.all(np.isfinite(R))
    log = compact_axis_angle_from_matrix(R)
    np.testing.assert_allclose(log, a, atol=1e-15, rtol=1e-6)
    np.testing.assert_allclose(compact_axis_angle_from_quaternion(
        quaternion_from_compact_axis_angle(a)), a, atol=1e-300, rtol=1e-12)


def test_log_of_identity_is_zero() -> None:
    assert np.array_equal(compact_axis_angle_from_matrix(np.eye(3)), np.zeros(3))


def test_quaternion_axis_angle_round_trip_against_scipy() -> None:
    q = random_quaternion(np.random.default_rng(9), 1000)
    a = compact_axis_angle_from_quaternion(q)
    np.testing.assert_allclose(a, Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_rotvec(), atol=1e-13)
    np.testing.assert_allclose(compact_axis_angle_from_quaternion(-q), a, atol=1e-13)
    q2 = quaternion_from_compact_axis_angle(a)
    np.testing.assert_allclose(np.abs(np.sum(q2 * q, axis=1)), 1.0, atol=1e-13)


# --- distances ----------------------------------------------------------------------------

@SETTINGS
@given(quat, quat)
def test_distance_is_symmetric_and_equals_angle(p: np.ndarray, q: np.ndarray) -> None:
    R1, R2 = matrix_from_quaternion(p), matrix_from_quaternion(q)
    d = rotation_distance(R1, R2)
    assert d == pytest.approx(rotation_distance(R2, R1), abs=1e-12)
    assert d == pytest.approx(np.linalg.norm(compact_axis_angle_from_matrix(R2 @ R1.T)),
                              abs=1e-9)
    assert d == pytest.approx(quaternion_distance(p, q), abs=1e-7)
    assert quaternion_distance(p, -q) == pytest.approx(quaternion_distance(p, q), abs=1e-12)
    assert 0.0 <= d <= np.pi


def test_distance_from_identity_is_rotation_angle() -> None:
    a = near_half_turns(np.random.default_rng(10), 100) * np.linspace(0, 1, 100)[:, None]
    R = matrix_from_compact_axis_angle(a)
    np.testing.assert_allclose(rotation_distance(np.eye(3), R), np.linalg.norm(a, axis=1),
                               atol=1e-14)
    assert rotation_distance(np.eye(3), np.eye(3)) == 0.0


# --- sign handling ------------------------------------------------------------------------

def test_make_quaternions_continuous_removes_sign_flips() -> None:
    rng = np.random.default_rng(11)
    q = slerp(random_quaternion(rng), random_quaternion(rng), np.linspace(0, 1, 50))
    flipped = q * rng.choice([-1.0, 1.0], (50, 1))
    flipped[0] = q[0]
    np.testing.assert_allclose(make_quaternions_continuous(flipped), q, atol=1e-15)


def test_pick_closest_quaternion() -> None:
    q = np.array([0.5, 0.5, -0.5, 0.5])
    assert np.array_equal(pick_closest_quaternion(q, q), q)
    assert np.array_equal(pick_closest_quaternion(-q, q), q)


# --- SLERP (A.29-A.37) --------------------------------------------------------------------

@SETTINGS
@given(quat, quat)
def test_slerp_stays_on_sphere_hits_ends_and_is_shortest_path(q0: np.ndarray,
                                                             q1: np.ndarray) -> None:
    s = np.linspace(0.0, 1.0, 41)
    q = slerp(q0, q1, s)
    assert q.shape == (41, 4)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-14)
    np.testing.assert_allclose(q[0], q0, atol=1e-14)
    np.testing.assert_allclose(q[-1], q1 if q0 @ q1 >= 0 else -q1, atol=1e-12)
    steps = quaternion_distance(q[1:], q[:-1])
    total = quaternion_distance(q0, q1)
    np.testing.assert_allclose(steps, total / 40, atol=1e-7)
    assert np.sum(steps) == pytest.approx(total, abs=1e-7)
    assert total <= np.pi + 1e-12


def test_slerp_of_scalar_and_of_equal_quaternions() -> None:
    q0 = np.array([1.0, 0.0, 0.0, 0.0])
    assert slerp(q0, q0, 0.5).shape == (4,)
    np.testing.assert_allclose(slerp(q0, q0, np.linspace(0, 1, 5)), np.tile(q0, (5, 1)))
    q1 = quaternion_from_compact_axis_angle([1e-12, 0.0, 0.0])
    q = slerp(q0, q1, np.array([0.25, 0.5]))
    np.testing.assert_allclose(compact_axis_angle_from_quaternion(q)[:, 0], [2.5e-13, 5e-13],
                               rtol=1e-6)


def test_slerp_matches_scipy_slerp() -> None:
    from scipy.spatial.transform import Slerp

    rng = np.random.default_rng(12)
    q0, q1 = random_quaternion(rng), random_quaternion(rng)
    s = np.linspace(0, 1, 30)
    ref = Slerp([0.0, 1.0], Rotation.from_quat(np.stack([q0, q1])[:, [1, 2, 3, 0]]))(s)
    np.testing.assert_allclose(matrix_from_quaternion(slerp(q0, q1, s)), ref.as_matrix(),
                               atol=1e-13)


@SETTINGS
@given(quat, quat)
def test_slerp_angular_velocity_matches_finite_differences(q0: np.ndarray,
                                                          q1: np.ndarray) -> None:
    T, h = 2.0, 1e-6
    t = np.linspace(0.05, 1.95, 20)

    def s_of(tt: np.ndarray) -> np.ndarray:
        u = tt / T
        return 6 * u**5 - 15 * u**4 + 10 * u**3

    u = t / T
    sd = (30 * u**4 - 60 * u**3 + 30 * u**2) / T
    omega = slerp_angular_velocity(q0, q1, s_of(t), sd)
    # World-frame angular velocity of q(t): log(q(t+h) q(t-h)*) / 2h.
    qp, qm = slerp(q0, q1, s_of(t + h)), slerp(q0, q1, s_of(t - h))
    fd = compact_axis_angle_from_quaternion(quaternion_multiply(qp, quaternion_conjugate(qm)))
    np.testing.assert_allclose(omega, fd / (2 * h), atol=1e-6)
    # A.34-A.37 equals the closed form sd * log(q1 q0*) along the shortest path.
    rel = quaternion_multiply(pick_closest_quaternion(q1, q0), quaternion_conjugate(q0))
    np.testing.assert_allclose(omega, sd[:, None] * compact_axis_angle_from_quaternion(rel),
                               atol=1e-12)


def test_slerp_angular_velocity_shape_and_broadcast() -> None:
    q0 = np.array([1.0, 0.0, 0.0, 0.0])
    q1 = np.array([np.cos(0.5), np.sin(0.5), 0.0, 0.0])  # 1 rad about x
    w = slerp_angular_velocity(q0, q1, np.linspace(0, 1, 7), 2.0)
    assert w.shape == (7, 3)
    np.testing.assert_allclose(w, np.tile([2.0, 0.0, 0.0], (7, 1)), atol=1e-14)
    with pytest.raises(ShapeError, match="equal length"):
        slerp_angular_velocity(q0, q1, np.zeros(3), np.zeros(4))


# --- poses and validation -----------------------------------------------------------------

def test_transform_pose_round_trip() -> None:
    rng = np.random.default_rng(13)
    p = np.column_stack([rng.normal(size=(100, 3)), rng.uniform(-3, 3, (100, 1)),
                         rng.uniform(-1.5, 1.5, (100, 1)), rng.uniform(-3, 3, (100, 1))])
    T = transform_from_pose(p)
    assert T.shape == (100, 4, 4)
    np.testing.assert_allclose(T[:, 3], np.tile([0, 0, 0, 1.0], (100, 1)))
    np.testing.assert_allclose(pose_from_transform(T), p, atol=1e-12)
    with pytest.raises(RotationError, match="bottom row"):
        pose_from_transform(np.ones((4, 4)))


def test_check_quaternion_normalises_within_tolerance() -> None:
    q = check_quaternion([0.7071, 0.7071, 0.0, 0.0])
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-15)


@pytest.mark.parametrize("bad, error, match", [
    ([1.0, 0.0, 0.0], ShapeError, r"shape \(\.\.\., 4\) as \[w, x, y, z\], got .* \(3,\)"),
    ([1.0, 1.0, 0.0, 0.0], RotationError, r"unit quaternion q .* got \|q\| = 1.41421"),
    ([0.0, 0.0, 0.0, 0.0], RotationError, r"normalise it"),
    ([np.nan, 0.0, 0.0, 1.0], NonFiniteError, r"finite values in q"),
    ("abc", ShapeError, r"numeric array"),
])
def test_bad_quaternions_raise_clear_errors(bad: object, error: type, match: str) -> None:
    with pytest.raises(error, match=match):
        matrix_from_quaternion(bad)  # type: ignore[arg-type]


def test_bad_matrices_raise_clear_errors() -> None:
    with pytest.raises(ShapeError, match=r"shape \(\.\.\., 3, 3\)"):
        quaternion_from_matrix(np.eye(4))
    with pytest.raises(RotationError, match=r"det\(R\) = -1"):
        compact_axis_angle_from_matrix(np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(RotationError, match=r"\|R\^T R - I\| = 3 .* at index \(1,\)"):
        euler_xyz_from_matrix(np.stack([np.eye(3), 2 * np.eye(3)]))
    with pytest.raises(NonFiniteError):
        check_matrix(np.full((3, 3), np.inf))
    with pytest.raises(ShapeError, match=r"shape \(4,\)"):
        slerp(np.ones((2, 4)) / 2, [1.0, 0.0, 0.0, 0.0], 0.5)


def test_random_generators_are_seeded_and_uniformly_signed() -> None:
    a = random_quaternion(np.random.default_rng(14), 20000)
    b = random_quaternion(np.random.default_rng(14), 20000)
    assert np.array_equal(a, b)
    assert random_quaternion(np.random.default_rng(0)).shape == (4,)
    np.testing.assert_allclose(a.mean(axis=0), 0.0, atol=0.02)
    R = random_matrix(np.random.default_rng(15))
    check_matrix(R)
