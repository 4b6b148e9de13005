"""Hexapod inverse kinematics (3.1)-(3.7) against an independent textbook formula."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from sim.hexapod import (
    GeometryError,
    HexapodGeometry,
    check_pose,
    default_geometry,
    joint_angles,
    leg_lengths,
    leg_vectors,
    limit_margins,
    neutral_top2base,
    top_rotation_angle,
)

GEOM = default_geometry()
angle = st.floats(-0.6, 0.6)
offset = st.floats(-0.08, 0.08)


def _pose(x: float, y: float, z: float, a: float, b: float, g: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("XYZ", [a, b, g]).as_matrix()  # intrinsic = Rx Ry Rz
    T[:3, 3] = [x, y, GEOM.neutral_height + z]
    return T


def _reference(T: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Leg by leg: joint positions in the base frame, then lengths and angles by arccos."""
    d, pb, pt = [], [], []
    for k in range(6):
        top = T[:3, :3] @ GEOM.top_joints[k] + T[:3, 3]
        leg = top - GEOM.base_joints[k]
        n = float(np.sqrt(leg @ leg))
        d.append(n)
        pb.append(np.arccos(np.clip(leg[2] / n, -1, 1)))
        pt.append(np.arccos(np.clip(leg @ T[:3, 2] / n, -1, 1)))
    return np.array(d), np.array(pb), np.array(pt)


@settings(max_examples=50, deadline=None)
@given(offset, offset, offset, angle, angle, angle)
def test_ik_matches_reference(x: float, y: float, z: float, a: float, b: float,
                              g: float) -> None:
    T = _pose(x, y, z, a, b, g)
    d_ref, pb_ref, pt_ref = _reference(T)
    np.testing.assert_allclose(leg_lengths(GEOM, T), d_ref, atol=1e-12)
    phi_b, phi_t = joint_angles(GEOM, T)
    np.testing.assert_allclose(phi_b, pb_ref, atol=1e-7)
    np.testing.assert_allclose(phi_t, pt_ref, atol=1e-7)
    rot = Rotation.from_matrix(T[:3, :3]).magnitude()
    np.testing.assert_allclose(top_rotation_angle(T), rot, atol=1e-10)


def test_batch_equals_single() -> None:
    rng = np.random.default_rng(3)
    Ts = np.stack([_pose(*rng.uniform(-0.05, 0.05, 3), *rng.uniform(-0.4, 0.4, 3))
                   for _ in range(7)])
    batch = limit_margins(GEOM, Ts)
    assert leg_vectors(GEOM, Ts).shape == (7, 6, 3)
    for n, T in enumerate(Ts):
        single = limit_margins(GEOM, T)
        for key in single:
            assert batch[key][n] == pytest.approx(single[key], abs=1e-14)
        assert bool(check_pose(GEOM, T)) == (min(single.values()) < 0)
    viol = check_pose(GEOM, Ts)
    assert {v.sample for v in viol} <= set(range(7))


def test_neutral_pose_is_symmetric_and_inside() -> None:
    T0 = neutral_top2base(GEOM)
    d = leg_lengths(GEOM, T0)
    assert np.ptp(d) < 1e-12 and GEOM.leg_length[0] < d[0] < GEOM.leg_length[1]
    phi_b, phi_t = joint_angles(GEOM, T0)
    np.testing.assert_allclose(phi_b, phi_t, atol=1e-12)  # parallel plates
    assert not check_pose(GEOM, T0)
    assert limit_margins(GEOM, T0)["top_rotation"] == pytest.approx(GEOM.max_top_rotation)


def test_violation_names_leg_and_limit() -> None:
    T = neutral_top2base(GEOM)
    T[2, 3] = 0.40  # every leg too long
    viol = check_pose(GEOM, T)
    assert {v.limit for v in viol} == {"leg_max"}
    assert sorted(v.leg or 0 for v in viol) == list(range(6))
    assert viol[0].describe().startswith("leg 1 leg_max")
    T = _pose(0, 0, 0, 0.0, 0.0, 0.7)  # 0.7 rad > pi/6
    names = {v.limit for v in check_pose(GEOM, T)}
    assert "top_rotation" in names
    assert limit_margins(GEOM, T)["top_rotation"] == pytest.approx(np.pi / 6 - 0.7)


def test_physical_base_angle_is_not_the_azimuth_reading() -> None:
    """(3.3) phi_b = pi/2 - rho (azimuth) differs from the angle to the base z axis."""
    T0 = neutral_top2base(GEOM)
    legs = leg_vectors(GEOM, T0)
    rho = np.arctan2(legs[:, 1], legs[:, 0])
    phi_b, _ = joint_angles(GEOM, T0)
    assert np.max(np.abs((np.pi / 2 - rho) - phi_b)) > 0.1
    np.testing.assert_allclose(np.cos(phi_b), legs[:, 2] / np.linalg.norm(legs, axis=1))


def test_geometry_round_trip_and_validation() -> None:
    g = HexapodGeometry.from_dict(GEOM.to_dict())
    assert g.to_dict() == GEOM.to_dict()
    with pytest.raises(GeometryError, match="base_joints with shape"):
        HexapodGeometry(base_joints=np.zeros((5, 3)))
    with pytest.raises(GeometryError, match="leg_length low <= high"):
        HexapodGeometry(leg_length=(0.3, 0.2))
    with pytest.raises(GeometryError, match="Unknown hexapod key"):
        HexapodGeometry.from_dict({"leg_lenght": [0.2, 0.3]})
    with pytest.raises(GeometryError, match="top2base"):
        leg_lengths(GEOM, np.eye(3))


def test_leg_jacobian_matches_finite_differences_of_the_leg_lengths() -> None:
    """Row k of the Jacobian times a small twist (v, w) is the change of leg length k."""
    from sim.hexapod.geometry import leg_jacobian

    rng = np.random.default_rng(3)
    for _ in range(5):
        T = _pose(*rng.uniform(-0.05, 0.05, 3), *rng.uniform(-0.3, 0.3, 3))
        J = leg_jacobian(GEOM.base_joints, GEOM.top_joints, T)
        twist = rng.normal(size=6) * 1e-6
        dT = np.eye(4)
        dT[:3, :3] = Rotation.from_rotvec(twist[3:]).as_matrix()
        T2 = T.copy()
        T2[:3, :3] = dT[:3, :3] @ T[:3, :3]
        T2[:3, 3] = T[:3, 3] + twist[:3]
        np.testing.assert_allclose(leg_lengths(GEOM, T2) - leg_lengths(GEOM, T), J @ twist,
                                   atol=1e-11)


def _joints(**change: object) -> dict[str, object]:
    d = GEOM.to_dict()
    d.update(change)
    return d


@pytest.mark.parametrize("change, words", [
    ({"base_joints": [[0.1, 0.0, 0.0]] * 2 + GEOM.base_joints[2:].tolist()},
     "base_joints[0] and base_joints[1] 0 mm apart (coincident joints)"),
    ({"top_joints": [[0.01 * k, 0.02 * k, 0.0] for k in range(6)]},
     "top_joints to span a plate, got six joints on one line"),
    ({"top_joints": (GEOM.base_joints - [0.0, 0.0, GEOM.neutral_height]).tolist()},
     "got leg 0 of 0 mm (zero-length leg)"),
    ({"top_joints": GEOM.base_joints.tolist()}, "singular one in the neutral pose"),
    ({"top_joints": (GEOM.base_joints * 0.5).tolist()}, "singular one in the neutral pose"),
    ({"base_joints": (GEOM.base_joints * 1e200).tolist()}, "base_joints within +-10 m"),
    ({"centering": [0, 0, 0.03, 1e300, 0, 0]}, "centering within +-100 rad"),
    ({"leg_length": [1e-9, 0.3]}, "leg_length within [0.001, 10] m"),
    ({"top_plate_radius": 1e100}, "top_plate_radius <= 10 m"),
])
def test_degenerate_geometry_is_refused_naming_what_is_degenerate(
        change: dict[str, object], words: str) -> None:
    with pytest.raises(GeometryError) as info:
        HexapodGeometry.from_dict(_joints(**change))
    assert words in str(info.value) and "\n" not in str(info.value)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=18, max_size=18))
def test_random_joints_give_a_geometry_or_a_geometry_error(values: list[float]) -> None:
    try:
        geom = HexapodGeometry.from_dict(_joints(base_joints=np.reshape(values, (6, 3)).tolist()))
    except GeometryError:
        return
    assert np.all(np.abs(geom.base_joints) <= 10.0)
