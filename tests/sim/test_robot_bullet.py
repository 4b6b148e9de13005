"""The same Panda URDF in PyBullet agrees with the Pinocchio model."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pybullet as p
import pytest

from sim.bullet_fields import DynamicsInfo, JointInfo
from sim.conventions import (
    bullet_from_pose7,
    pose7_from_bullet,
    pose7_from_transform,
    transform_from_pose7,
    wxyz_from_xyzw,
    xyzw_from_wxyz,
)
from sim.robot import (
    FLANGE_LINK,
    TOOL_LINK,
    BulletRobot,
    RobotError,
    RobotModel,
    UnknownFrameError,
    load_panda,
    panda_params,
)

BASE_POSE = np.array([0.4, -0.2, 0.8, np.cos(0.35), 0.0, 0.0, np.sin(0.35)])


@pytest.fixture(scope="module")
def client() -> Iterator[int]:
    cid = p.connect(p.DIRECT)
    p.setGravity(0.0, 0.0, -9.81, physicsClientId=cid)
    p.setPhysicsEngineParameter(fixedTimeStep=1e-3, physicsClientId=cid)
    yield cid
    p.disconnect(physicsClientId=cid)


@pytest.fixture(scope="module")
def model() -> RobotModel:
    return RobotModel()


@pytest.fixture(scope="module")
def robot(client: int) -> BulletRobot:
    return load_panda(client)


def _pose_close(a: np.ndarray, b: np.ndarray, atol: float) -> None:
    np.testing.assert_allclose(a[:3], b[:3], atol=atol)
    np.testing.assert_allclose(transform_from_pose7(a)[:3, :3], transform_from_pose7(b)[:3, :3],
                               atol=atol)


def test_conventions_round_trip() -> None:
    rng = np.random.default_rng(0)
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    np.testing.assert_array_equal(wxyz_from_xyzw(xyzw_from_wxyz(q)), q)
    assert wxyz_from_xyzw([1, 2, 3, 4]).tolist() == [4, 1, 2, 3]
    pose = np.concatenate([rng.normal(size=3), q if q[0] >= 0 else -q])
    np.testing.assert_allclose(pose7_from_transform(transform_from_pose7(pose)), pose,
                               atol=1e-12)
    pos, orn = bullet_from_pose7(pose)
    np.testing.assert_allclose(pose7_from_bullet(pos, orn), pose, atol=1e-12)
    # PyBullet's own matrix of the xyzw quaternion equals ours.
    R = np.array(p.getMatrixFromQuaternion(orn)).reshape(3, 3)
    np.testing.assert_allclose(R, transform_from_pose7(pose)[:3, :3], atol=1e-12)


def test_joints_and_links_are_named(robot: BulletRobot, client: int) -> None:
    assert robot.joint_names == tuple(f"panda_joint{i}" for i in range(1, 8))
    for name, j in zip(robot.joint_names, robot.joint_indices, strict=True):
        info = JointInfo.of(p.getJointInfo(robot.body_id, int(j), physicsClientId=client))
        assert info.name == name and info.type == p.JOINT_REVOLUTE
        k = int(name[-1]) - 1
        assert info.lower_limit == pytest.approx(panda_params().lower[k])
        assert info.max_velocity == pytest.approx(panda_params().velocity[k])
    assert {FLANGE_LINK, TOOL_LINK, "panda_link0"} <= set(robot.link_indices)
    with pytest.raises(UnknownFrameError, match="tool_changer_face"):
        robot.link_pose("panda_hand")


def test_bullet_uses_the_urdf_inertials(robot: BulletRobot, client: int) -> None:
    params = panda_params()
    for k, link in enumerate(params.links):
        index = robot.link_index(f"panda_link{k + 1}")
        dyn = DynamicsInfo.of(p.getDynamicsInfo(robot.body_id, index, physicsClientId=client))
        assert dyn.mass == pytest.approx(link.mass)
        np.testing.assert_allclose(sorted(dyn.local_inertia_diagonal),
                                   np.linalg.eigvalsh(link.matrix()), rtol=1e-6, atol=1e-9)


def test_bullet_fk_equals_pinocchio_fk(model: RobotModel, client: int) -> None:
    robot = load_panda(client, BASE_POSE)
    base2world = transform_from_pose7(BASE_POSE)
    _pose_close(robot.base_pose(), BASE_POSE, 1e-6)   # Bullet keeps the inertial frame in float
    rng = np.random.default_rng(1)
    for _ in range(50):
        q = rng.uniform(model.limits.lower, model.limits.upper)
        robot.reset_joints(q)
        np.testing.assert_allclose(robot.joint_positions(), q, atol=1e-12)
        for name in ("panda_link3", "panda_link7", FLANGE_LINK, TOOL_LINK):
            expected = pose7_from_transform(base2world @ model.frame_transform(q, name))
            _pose_close(robot.link_pose(name), expected, 1e-6)
        _pose_close(robot.tool_pose(),
                    pose7_from_transform(base2world @ model.tool_transform(q)), 1e-6)
    p.removeBody(robot.body_id, physicsClientId=client)


def test_gravity_and_rnea_equal_bullet_inverse_dynamics(model: RobotModel, robot: BulletRobot
                                                        ) -> None:
    rng = np.random.default_rng(2)
    zero = np.zeros(7)
    worst_g = worst = 0.0
    for _ in range(30):
        q = rng.uniform(model.limits.lower, model.limits.upper)
        qd, qdd = rng.normal(size=7), rng.normal(size=7)
        worst_g = max(worst_g, float(np.max(np.abs(
            model.gravity_torques(q) - robot.inverse_dynamics(q, zero, zero)))))
        worst = max(worst, float(np.max(np.abs(
            model.rnea(q, qd, qdd) - robot.inverse_dynamics(q, qd, qdd)))))
    assert worst_g < 1e-8 and worst < 1e-6


def test_gravity_torques_hold_the_arm_still(model: RobotModel, client: int) -> None:
    robot = load_panda(client, [0.0, 2.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    q0 = model.home + np.array([0.3, 0.4, -0.2, 0.3, 0.5, -0.3, 0.2])
    robot.reset_joints(q0)
    for _ in range(500):
        q, _qd = robot.joint_states()
        tau = model.gravity_torques(q)
        robot.set_torques(tau)
        p.stepSimulation(physicsClientId=client)
    assert robot.control_mode == "torque"
    np.testing.assert_allclose(robot.joint_positions(), q0, atol=1e-8)
    np.testing.assert_allclose(robot.applied_torques(), tau)
    # Without the torques it falls.
    robot.set_torques(np.zeros(7))
    for _ in range(200):
        p.stepSimulation(physicsClientId=client)
    assert np.max(np.abs(robot.joint_positions() - q0)) > 0.1
    p.removeBody(robot.body_id, physicsClientId=client)


def test_position_control_reaches_target_and_reports_motor_torques(model: RobotModel,
                                                                   client: int) -> None:
    robot = load_panda(client, [0.0, -2.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    target = model.home + 0.1
    robot.set_position_targets(target)
    for _ in range(1500):
        p.stepSimulation(physicsClientId=client)
    assert robot.control_mode == "position"
    np.testing.assert_allclose(robot.joint_positions(), target, atol=2e-3)
    # At rest the motors carry gravity.
    np.testing.assert_allclose(robot.applied_torques(), model.gravity_torques(target), atol=0.5)
    robot.set_velocity_targets(np.zeros(7))
    assert robot.control_mode == "velocity"
    p.removeBody(robot.body_id, physicsClientId=client)


def test_every_call_goes_to_its_own_client(tmp_path) -> None:  # type: ignore[no-untyped-def]
    a, b = p.connect(p.DIRECT), p.connect(p.DIRECT)
    try:
        robot = load_panda(b, urdf_dir=tmp_path)
        assert (tmp_path / "panda.urdf").is_file()
        assert p.getNumBodies(physicsClientId=a) == 0
        assert p.getNumBodies(physicsClientId=b) == 1
        robot.reset_joints(np.zeros(7))
        assert robot.client_id == b
    finally:
        p.disconnect(physicsClientId=a)
        p.disconnect(physicsClientId=b)


def test_no_self_penetration_at_home(client: int) -> None:
    robot = load_panda(client, [3.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0], self_collision=True)
    p.performCollisionDetection(physicsClientId=client)
    contacts = p.getContactPoints(robot.body_id, robot.body_id, physicsClientId=client)
    assert all(c[8] >= 0.0 for c in contacts)   # field 8: contact distance
    p.removeBody(robot.body_id, physicsClientId=client)


def test_bad_inputs_are_refused(robot: BulletRobot, client: int) -> None:
    with pytest.raises(RobotError, match="base_pose"):
        load_panda(client, [0.0, 0.0, 0.0])
    with pytest.raises(RobotError, match="7 finite"):
        robot.reset_joints(np.zeros(6))
    with pytest.raises(RobotError, match="tau"):
        robot.set_torques([np.nan] * 7)
