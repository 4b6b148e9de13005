"""Reconfiguration paths of the top plates (3.23): minimum jerk + SLERP, dense limit checks."""

from __future__ import annotations

import json

import numpy as np
import pytest

from sim.hexapod import HexapodGeometry, check_pose, neutral_top2base
from sim.hexapod.geometry import joints_on_circle
from sim.hexapod.kinematics import leg_lengths
from sim.layout.examples_headlights import headlights_problem
from sim.layout.optimise import optimise
from sim.layout.paths import (
    MIN_SAMPLES_PER_SEGMENT,
    check_route,
    minimum_jerk_progress,
    plan_hexapod,
    plan_reconfiguration,
    segment_poses,
)
from sim.layout.problem import problem_from_dict
from sim.layout.solution import LayoutSolution
from skills.rotations import (
    matrix_from_quaternion,
    pose_from_transform,
    rotation_distance,
    transform_from_pose,
)

#: Joints on one circle of radius 0.1 m at both plates, the top ones turned alternately by
#: +-5 deg: legs nearly vertical in the neutral pose (the leg lengths are close to the plate
#: height, which keeps the figures below simple). Exactly vertical legs would be a singular
#: platform (it could not hold the plate sideways), which the geometry refuses.
JOINTS = joints_on_circle(0.1, np.deg2rad([0, 60, 120, 180, 240, 300]))
TOP = joints_on_circle(0.1, np.deg2rad(np.array([0, 60, 120, 180, 240, 300])
                                       + np.array([5, -5] * 3)))
VERTICAL = HexapodGeometry(base_joints=JOINTS, top_joints=TOP, leg_length=(0.2, 0.32))


def _pose(x: float, y: float, z: float, a: float = 0.0, b: float = 0.0, g: float = 0.0
          ) -> np.ndarray:
    return transform_from_pose([x, y, z, a, b, g])


def test_minimum_jerk_progress_is_the_quintic_of_a28() -> None:
    tau = np.linspace(0.0, 1.0, 101)
    T, ti, tf = 3.0, 0.2, 1.7
    t = tau * T
    a4, a5, a6 = 10 * (tf - ti) / T**3, -15 * (tf - ti) / T**4, 6 * (tf - ti) / T**5
    expected = a6 * t**5 + a5 * t**4 + a4 * t**3 + ti  # (A.21)-(A.27)
    np.testing.assert_allclose(ti + (tf - ti) * minimum_jerk_progress(tau), expected, atol=1e-12)
    h = 1e-6
    for end in (0.0, 1.0):
        slope = (minimum_jerk_progress(np.array([min(end + h, 1.0)]))
                 - minimum_jerk_progress(np.array([max(end - h, 0.0)]))) / h
        assert abs(float(slope[0])) < 1e-5  # at rest at both ends


def test_segment_is_a_straight_line_and_a_slerp() -> None:
    A = _pose(0.01, -0.02, 0.24, 0.2, -0.1, 0.3)
    B = _pose(-0.03, 0.02, 0.27, -0.1, 0.2, -0.2)
    P = segment_poses(A, B, 201)
    np.testing.assert_allclose(P[0], A, atol=1e-12)
    np.testing.assert_allclose(P[-1], B, atol=1e-12)
    d = B[:3, 3] - A[:3, 3]
    s = (P[:, :3, 3] - A[:3, 3]) @ d / (d @ d)
    np.testing.assert_allclose(P[:, :3, 3], A[:3, 3] + s[:, None] * d, atol=1e-12)
    # Orientation: rotation angle from A is s times the whole angle (constant axis, A.29).
    whole = float(rotation_distance(A[:3, :3], B[:3, :3]))
    angles = np.array([float(rotation_distance(A[:3, :3], R)) for R in P[:, :3, :3]])
    np.testing.assert_allclose(angles, s * whole, atol=1e-9)


def test_dense_check_catches_a_violation_between_valid_endpoints() -> None:
    T0 = neutral_top2base(VERTICAL)
    A, B = _pose(0.08, 0.0, 0.19), _pose(-0.08, 0.0, 0.19)
    # Endpoint-only checking passes: every leg is at least 0.203 m long at A and at B, but
    # halfway the plate is 0.19 m above the base and the legs about as short.
    assert not check_pose(VERTICAL, A) and not check_pose(VERTICAL, B)
    kw = {"duration_per_segment": 1.0, "samples_per_segment": MIN_SAMPLES_PER_SEGMENT}
    direct = check_route(VERTICAL, [A, B], "direct", **kw)
    assert not direct.valid
    # Near the middle: no leg is shorter than the plate's height 0.19 m, and the middle pose
    # itself already has its shortest leg there.
    middle = leg_lengths(VERTICAL, _pose(0.0, 0.0, 0.19)[None])[0].min()
    assert 0.19 - 0.2 - 1e-9 <= direct.margins["leg_min"] <= middle - 0.2
    assert "leg_min" in (direct.violation or "") and "segment 1 of 1" in (direct.violation or "")
    via = check_route(VERTICAL, [A, T0, B], "via_neutral", **kw)
    assert via.valid and via.times.shape == (2 * (MIN_SAMPLES_PER_SEGMENT - 1) + 1,)
    hp = plan_hexapod("H1", VERTICAL, np.eye(4), A, B, T0, **kw)
    assert hp.valid and hp.chosen is not None and hp.chosen.name == "via_neutral"
    assert not hp.direct.valid


def _one_hexapod_problem(geom: HexapodGeometry, tops: list[np.ndarray]
                         ) -> tuple[object, LayoutSolution]:
    """A problem with hexapod H1 at the origin whose top plate is at ``tops[j]`` for W_j."""
    d = {"hexapod": {k: v for k, v in geom.to_dict().items()},
         "hexapods": [{"name": "H1"}],
         "workpieces": [{"name": f"W{j + 1}", "desired_pose": [0, 0, 0.3, 0, 0, 0],
                         "anchors": [{"pose": [0, 0, 0, 0, 0, 0], "conical": False}]}
                        for j in range(len(tops))]}
    problem = problem_from_dict(d)
    C = transform_from_pose(geom.centering)
    poses = np.array([pose_from_transform(T @ C) for T in tops])  # T = W C^-1 (3.9)
    sol = LayoutSolution(
        status="optimal", objective=0.0, iterations=0, build_seconds=0.0, solve_seconds=0.0,
        hexapod_names=["H1"], workpiece_names=[f"W{j + 1}" for j in range(len(tops))],
        bases=np.zeros((1, 6)), workpieces=poses, theta=np.zeros((len(tops), 1)),
        top_plates=np.array([[pose_from_transform(T)] for T in tops]), margins={},
        max_violation=0.0)
    return problem, sol


def test_plan_outputs_world_trajectories_ready_for_the_robot() -> None:
    A, B = _pose(0.08, 0.0, 0.19), _pose(-0.08, 0.0, 0.19)
    problem, sol = _one_hexapod_problem(VERTICAL, [A, B])
    plan = plan_reconfiguration(problem, sol, "W1", "W2", duration_per_segment=1.5)
    assert plan.status == "ok" and plan.reason is None
    hp = plan.hexapods[0]
    poses = hp.poses_world()
    assert poses.shape[1] == 7 and hp.chosen is not None
    np.testing.assert_allclose(np.linalg.norm(poses[:, 3:], axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(poses[0, :3], A[:3, 3], atol=1e-12)
    np.testing.assert_allclose(poses[-1, :3], B[:3, 3], atol=1e-12)
    np.testing.assert_allclose(matrix_from_quaternion(poses[-1, 3:]), B[:3, :3], atol=1e-12)
    mid = poses.shape[0] // 2
    np.testing.assert_allclose(poses[mid, :3], [0, 0, VERTICAL.neutral_height], atol=1e-12)
    assert np.all(np.diff(hp.chosen.times) > 0) and hp.chosen.times[-1] == pytest.approx(3.0)
    d = json.loads(json.dumps(plan.to_dict()))
    assert d["hexapods"][0]["route"] == "via_neutral"
    assert d["hexapods"][0]["direct"]["valid"] is False
    assert len(d["hexapods"][0]["poses_world"]) == len(d["hexapods"][0]["times"])
    t, lengths = plan.leg_lengths(0, "direct")
    assert lengths.shape == (t.shape[0], 6) and lengths.min() < 0.2


def test_refusal_names_hexapod_leg_limit_and_where() -> None:
    # z0 = 0.40 m puts T0 (and every via pose tried) beyond d_max = 0.32 m.
    geom = HexapodGeometry(base_joints=JOINTS, top_joints=TOP, leg_length=(0.2, 0.32),
                           neutral_height=0.40)
    problem, sol = _one_hexapod_problem(geom, [_pose(0.02, 0.0, 0.25), _pose(-0.02, 0.0, 0.25)])
    plan = plan_reconfiguration(problem, sol, "W1", "W2")
    assert plan.status == "refused"
    reason = plan.reason or ""
    assert reason.startswith("H1:")
    assert "leg " in reason and "leg_max" in reason
    assert "t = " in reason and "segment 1 of 2" in reason and "% along it" in reason
    assert not plan.hexapods[0].valid and len(plan.hexapods[0].tried) > 1
    assert "poses_world" not in plan.to_dict()["hexapods"][0]


def test_bad_arguments_are_refused_at_the_boundary() -> None:
    problem, sol = _one_hexapod_problem(VERTICAL, [_pose(0, 0, 0.25), _pose(0, 0, 0.26)])
    with pytest.raises(ValueError, match="samples_per_segment"):
        plan_reconfiguration(problem, sol, "W1", "W2", samples_per_segment=50)
    with pytest.raises(ValueError, match="W3"):
        plan_reconfiguration(problem, sol, "W1", "W3")
    with pytest.raises(ValueError, match="duration"):
        plan_reconfiguration(problem, sol, "W1", "W2", duration_per_segment=0.0)


def test_headlight_change_goes_through_the_neutral_pose() -> None:
    problem = problem_from_dict(headlights_problem(collisions=False))
    sol = optimise(problem)
    plan = plan_reconfiguration(problem, sol, "X07", "X82")
    assert plan.status == "ok"
    for hp in plan.hexapods:
        assert hp.chosen is not None and hp.chosen.name == "via_neutral"
        B = transform_from_pose(sol.bases[plan.hexapods.index(hp)])
        mid = hp.poses_world()[MIN_SAMPLES_PER_SEGMENT - 1]
        np.testing.assert_allclose(mid[:3], (B @ neutral_top2base())[:3, 3], atol=1e-12)


def test_a_violating_neutral_pose_falls_back_to_a_shifted_via_pose() -> None:
    # z0 = 0.335 m: T0 itself is beyond d_max = 0.32 m, T0 lowered by 20 mm is inside.
    geom = HexapodGeometry(base_joints=JOINTS, top_joints=TOP, leg_length=(0.2, 0.32),
                           neutral_height=0.335)
    A, B = _pose(0.03, 0.0, 0.25), _pose(-0.03, 0.01, 0.26)
    hp = plan_hexapod("H1", geom, np.eye(4), A, B, neutral_top2base(geom),
                      duration_per_segment=1.0, samples_per_segment=MIN_SAMPLES_PER_SEGMENT)
    assert not hp.via_neutral.valid and "leg_max" in (hp.via_neutral.violation or "")
    assert hp.chosen is not None and hp.chosen.name == "via_neutral_lowered_20mm"
    np.testing.assert_allclose(hp.chosen.waypoints[1][:3, 3], [0.0, 0.0, 0.315], atol=1e-12)
    assert [r.name for r in hp.tried][:4] == ["via_neutral", "via_neutral_raised_10mm",
                                              "via_neutral_lowered_10mm",
                                              "via_neutral_raised_20mm"]
