"""The Panda URDF and its Pinocchio model against independent textbook formulas."""

from __future__ import annotations

import subprocess
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.robot import (
    FLANGE_LINK,
    TOOL_LINK,
    IKError,
    RobotError,
    RobotModel,
    UnknownFrameError,
    panda_params,
    panda_urdf,
    write_panda_urdf,
)

# Datasheet values (FCI "Limits for Panda"), typed in here independently of the package YAML.
DATASHEET: dict[str, list[float]] = {
    "lower": [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973],
    "upper": [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973],
    "velocity": [2.1750, 2.1750, 2.1750, 2.1750, 2.6100, 2.6100, 2.6100],
    "acceleration": [15, 7.5, 10, 12.5, 15, 20, 20],
    "jerk": [7500, 3750, 5000, 6250, 7500, 10000, 10000],
    "effort": [87, 87, 87, 87, 12, 12, 12],
    "effort_rate": [1000] * 7,
}
# FCI modified-DH table (a_{i-1}, d_i, alpha_{i-1}) and the flange offset.
DH = [(0.0, 0.333, 0.0), (0.0, 0.0, -np.pi / 2), (0.0, 0.316, np.pi / 2),
      (0.0825, 0.0, np.pi / 2), (-0.0825, 0.384, -np.pi / 2), (0.0, 0.0, np.pi / 2),
      (0.088, 0.0, np.pi / 2)]
FLANGE_D = 0.107
TOOL_CHANGER_HEIGHT = 0.030
G = 9.81


@pytest.fixture(scope="module")
def model() -> RobotModel:
    return RobotModel()


def _rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def _rot_z(t: float) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def _trans(x: float, y: float, z: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = [x, y, z]
    return T


def dh_frames(q: np.ndarray) -> list[np.ndarray]:
    """Craig's modified DH: frames 1..7, flange and tool changer face, in the base frame."""
    T = np.eye(4)
    out = []
    for (a, d, alpha), qi in zip(DH, q, strict=True):
        T = T @ _rot_x(alpha) @ _trans(a, 0, 0) @ _rot_z(qi) @ _trans(0, 0, d)
        out.append(T)
    out.append(T @ _trans(0, 0, FLANGE_D))
    out.append(out[-1] @ _trans(0, 0, TOOL_CHANGER_HEIGHT))
    return out


def _random_q(rng: np.random.Generator, model: RobotModel, inset: float = 0.0) -> np.ndarray:
    return rng.uniform(model.limits.lower + inset, model.limits.upper - inset)


q_strategy = st.integers(0, 2**32 - 1).map(lambda s: np.random.default_rng(s))


@settings(max_examples=50, deadline=None)
@given(rng=q_strategy)
def test_forward_kinematics_matches_modified_dh(model: RobotModel, rng: np.random.Generator
                                                ) -> None:
    q = _random_q(rng, model)
    frames = dh_frames(q)
    names = [f"panda_link{i}" for i in range(1, 8)] + [FLANGE_LINK, TOOL_LINK]
    for name, T in zip(names, frames, strict=True):
        np.testing.assert_allclose(model.frame_transform(q, name), T, atol=1e-12)
    pose = model.tool_pose(q)
    np.testing.assert_allclose(pose[:3], frames[-1][:3, 3], atol=1e-12)
    assert pose[3] >= 0.0 and abs(np.linalg.norm(pose[3:]) - 1.0) < 1e-12


def test_home_flange_is_the_known_ready_pose(model: RobotModel) -> None:
    # The "ready" pose: flange 0.307 m in front of and 0.590 m above the base, pointing down.
    T = model.flange_transform(model.home)
    np.testing.assert_allclose(T[:3, 3], [0.3069, 0.0, 0.5903], atol=1e-4)
    np.testing.assert_allclose(T[:3, 2], [0.0, 0.0, -1.0], atol=1e-12)


def test_urdf_origins_equal_franka_ros_origins() -> None:
    root = ET.fromstring(panda_urdf())
    joints = {j.get("name"): j for j in root.iter("joint")}
    for k, (xyz, rpy) in enumerate(panda_params().urdf_origins):
        origin = joints[f"panda_joint{k + 1}"].find("origin")
        assert origin is not None
        np.testing.assert_allclose([float(v) for v in origin.get("xyz", "").split()], xyz,
                                   atol=1e-12)
        np.testing.assert_allclose([float(v) for v in origin.get("rpy", "").split()], rpy,
                                   atol=1e-12)


def test_urdf_is_deterministic(tmp_path) -> None:  # type: ignore[no-untyped-def]
    text = panda_urdf()
    assert text == panda_urdf()
    assert write_panda_urdf(tmp_path).read_text() == text
    code = "from sim.robot.urdf import panda_urdf; import sys; sys.stdout.write(panda_urdf())"
    other = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           check=True).stdout
    assert other == text
    assert "tool_changer" not in panda_urdf(None)
    with pytest.raises(RobotError, match="tool_changer"):
        panda_urdf("gripper")  # type: ignore[arg-type]
    with pytest.raises(RobotError, match="existing directory"):
        write_panda_urdf(tmp_path / "missing")


def test_limits_match_datasheet(model: RobotModel) -> None:
    for key, values in DATASHEET.items():
        np.testing.assert_allclose(getattr(model.limits, key), values, rtol=0, atol=1e-12)
    # The URDF carries the same position, velocity and effort limits.
    np.testing.assert_allclose(model.model.lowerPositionLimit, DATASHEET["lower"], atol=1e-12)
    np.testing.assert_allclose(model.model.upperPositionLimit, DATASHEET["upper"], atol=1e-12)
    np.testing.assert_allclose(model.model.velocityLimit, DATASHEET["velocity"], atol=1e-12)
    np.testing.assert_allclose(model.model.effortLimit, DATASHEET["effort"], atol=1e-12)
    assert model.joint_names == tuple(f"panda_joint{i}" for i in range(1, 8))


def test_check_limits_names_each_violation(model: RobotModel) -> None:
    q = model.home.copy()
    assert model.check_limits(q, np.zeros(7), np.zeros(7)) == []
    q[3] = 0.0                     # above joint 4's upper bound -0.0698
    qd = np.zeros(7)
    qd[6] = -3.0                   # beyond 2.61 rad/s
    tau = np.zeros(7)
    tau[4] = 12.5                  # beyond 12 Nm
    out = model.check_limits(q, qd, tau)
    assert [(v.joint, v.quantity) for v in out] == [
        ("panda_joint4", "position"), ("panda_joint7", "velocity"), ("panda_joint5", "torque")]
    assert out[0].limit == pytest.approx(-0.0698) and out[0].excess == pytest.approx(0.0698)
    assert out[1].limit == pytest.approx(-2.61) and out[2].excess == pytest.approx(0.5)
    traj = np.tile(model.home, (5, 1))
    traj[3, 0] = 3.0
    (v,) = model.check_limits(traj)
    assert (v.sample, v.joint) == (3, "panda_joint1") and "panda_joint1" in str(v)
    assert model.check_limits(q=q, tolerance=0.1) == []
    with pytest.raises(RobotError, match=r"shape \(7,\) or \(K, 7\)"):
        model.check_limits(np.zeros(6))


@settings(max_examples=30, deadline=None)
@given(rng=q_strategy)
def test_jacobian_matches_finite_differences(model: RobotModel, rng: np.random.Generator
                                             ) -> None:
    q = _random_q(rng, model, inset=1e-3)
    J = model.jacobian(q)
    h = 1e-6
    Jfd = np.empty((6, 7))
    for i in range(7):
        dq = np.zeros(7)
        dq[i] = h
        Tp, Tm = model.tool_transform(q + dq), model.tool_transform(q - dq)
        Jfd[:3, i] = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
        Jfd[3:, i] = pin.log3(Tp[:3, :3] @ Tm[:3, :3].T) / (2 * h)
    np.testing.assert_allclose(J, Jfd, atol=1e-7)


def test_inverse_kinematics_round_trip(model: RobotModel) -> None:
    rng = np.random.default_rng(5)
    for _ in range(40):
        q_true = _random_q(rng, model, inset=0.05)
        T = model.tool_transform(q_true)
        seed = np.clip(q_true + rng.normal(0.0, 0.3, 7), model.limits.lower, model.limits.upper)
        q = model.inverse_kinematics(T, seed)
        assert np.all(q >= model.limits.lower) and np.all(q <= model.limits.upper)
        T_reached = model.tool_transform(q)
        assert np.linalg.norm(T_reached[:3, 3] - T[:3, 3]) <= 1e-5
        assert np.linalg.norm(pin.log3(T_reached[:3, :3] @ T[:3, :3].T)) <= 1e-4
    # Same through the 7-vector interface, on the flange.
    q_true = _random_q(rng, model, inset=0.05)
    q = model.inverse_kinematics_pose(model.flange_pose(q_true), q_true + 0.1, FLANGE_LINK)
    np.testing.assert_allclose(model.flange_pose(q)[:3], model.flange_pose(q_true)[:3],
                               atol=1e-5)


def test_inverse_kinematics_reports_unreachable_target(model: RobotModel) -> None:
    T = np.eye(4)
    T[:3, 3] = [1.5, 0.0, 0.5]           # beyond the Panda's 0.855 m reach
    with pytest.raises(IKError, match=r"residuals .* m") as info:
        model.inverse_kinematics(T, model.home, max_iterations=50)
    assert info.value.position_residual > 0.5
    assert info.value.q_best is not None
    with pytest.raises(IKError):
        model.inverse_kinematics(T, model.home, max_iterations=20, restarts=2,
                                 rng=np.random.default_rng(0))
    with pytest.raises(RobotError, match="rng"):
        model.inverse_kinematics(T, model.home, restarts=1)
    with pytest.raises(UnknownFrameError, match="panda_link8"):
        model.inverse_kinematics(T, model.home, frame="nope")


def test_inverse_kinematics_uses_restarts(model: RobotModel) -> None:
    rng = np.random.default_rng(11)
    q_true = _random_q(rng, model, inset=0.05)
    T = model.tool_transform(q_true)
    far_seed = np.where(q_true > (model.limits.lower + model.limits.upper) / 2,
                        model.limits.lower, model.limits.upper)
    q = model.inverse_kinematics(T, far_seed, restarts=10, rng=np.random.default_rng(1))
    np.testing.assert_allclose(model.tool_transform(q)[:3, 3], T[:3, 3], atol=1e-5)


def _gravity_textbook(q: np.ndarray) -> np.ndarray:
    """g_i = -sum_{k >= i} m_k g_vec . (z_i x (c_k - o_i)) with frames from the DH helper."""
    p = panda_params()
    frames = dh_frames(q)
    bodies = [(li.mass, frames[k] @ np.append(li.com, 1.0)) for k, li in enumerate(p.links)]
    m_tc = p.tool_changer_mass
    bodies.append((m_tc, frames[7] @ np.array([0, 0, p.tool_changer_height / 2, 1.0])))
    g_vec = np.array([0.0, 0.0, -G])
    tau = np.zeros(7)
    for i in range(7):
        z, o = frames[i][:3, 2], frames[i][:3, 3]
        for k, (m, c) in enumerate(bodies):
            if k >= i:
                tau[i] -= m * g_vec @ np.cross(z, c[:3] - o)
    return tau


@settings(max_examples=30, deadline=None)
@given(rng=q_strategy)
def test_gravity_torques_match_textbook_sum(model: RobotModel, rng: np.random.Generator
                                            ) -> None:
    q = _random_q(rng, model)
    np.testing.assert_allclose(model.gravity_torques(q), _gravity_textbook(q), atol=1e-10)


def test_static_equilibrium_and_mass_matrix(model: RobotModel) -> None:
    rng = np.random.default_rng(2)
    for _ in range(10):
        q = _random_q(rng, model)
        g = model.gravity_torques(q)
        np.testing.assert_allclose(model.rnea(q, np.zeros(7), np.zeros(7)), g, atol=1e-12)
        # Forward dynamics with tau = g(q) at rest: no acceleration.
        qdd = pin.aba(model.model, model.data, q, np.zeros(7), g)
        np.testing.assert_allclose(qdd, 0.0, atol=1e-9)
        a = rng.normal(size=7)
        M = model.mass_matrix(q)
        np.testing.assert_allclose(model.rnea(q, np.zeros(7), a) - g, M @ a, atol=1e-10)
        np.testing.assert_allclose(M, M.T)
        assert np.all(np.linalg.eigvalsh(M) > 0)


def test_rnea_with_wrench_equals_jacobian_transpose(model: RobotModel) -> None:
    rng = np.random.default_rng(3)
    for frame in (None, FLANGE_LINK, "panda_link5"):
        q, qd, qdd = _random_q(rng, model), rng.normal(size=7), rng.normal(size=7)
        w = rng.normal(size=6) * [20, 20, 20, 2, 2, 2]
        expected = model.rnea(q, qd, qdd) - model.jacobian(q, frame).T @ w
        np.testing.assert_allclose(model.rnea(q, qd, qdd, w, frame), expected, atol=1e-10)
    # A 1 kg mass hanging at the tool frame: the wrench of its weight equals a heavier tool.
    q = model.home
    hang = model.rnea(q, np.zeros(7), np.zeros(7), [0, 0, -G, 0, 0, 0])
    J = model.jacobian(q)
    np.testing.assert_allclose(hang - model.gravity_torques(q), J[2] * G, atol=1e-10)


def test_torques_along_matches_pointwise_rnea(model: RobotModel) -> None:
    rng = np.random.default_rng(4)
    K = 20
    q = np.array([_random_q(rng, model) for _ in range(K)])
    qd, qdd, w = rng.normal(size=(K, 7)), rng.normal(size=(K, 7)), rng.normal(size=(K, 6))
    tau = model.torques_along(q, qd, qdd)
    assert tau.shape == (K, 7)
    for k in (0, K - 1):
        np.testing.assert_allclose(tau[k], model.rnea(q[k], qd[k], qdd[k]), atol=1e-12)
    tau_w = model.torques_along(q, qd, qdd, w)
    np.testing.assert_allclose(tau_w[5], model.rnea(q[5], qd[5], qdd[5], w[5]), atol=1e-12)
    with pytest.raises(RobotError, match=r"\(20, 7\)"):
        model.torques_along(q, qd[:-1], qdd)
    with pytest.raises(RobotError, match=r"\(20, 6\)"):
        model.torques_along(q, qd, qdd, w[:, :3])


def test_friction_torques_follow_gaz_sigmoid(model: RobotModel) -> None:
    np.testing.assert_allclose(model.friction_torques(np.zeros(7)), 0.0, atol=1e-15)
    fast = model.friction_torques(np.full(7, 2.0))
    slow = model.friction_torques(np.full(7, -2.0))
    phi1 = panda_params().friction_phi[0]
    assert np.all(fast > 0) and np.all(slow < 0)
    assert np.all(fast - slow <= phi1 + 1e-12)


def test_model_without_tool_uses_flange_as_tool_frame() -> None:
    bare = RobotModel(None)
    assert bare.tool_frame == FLANGE_LINK and TOOL_LINK not in bare.frame_names
    q = bare.home
    np.testing.assert_allclose(bare.tool_transform(q), bare.flange_transform(q))
    # The tool changer's 0.3 kg adds gravity torque on the shoulder.
    assert abs(RobotModel().gravity_torques(q)[1]) > abs(bare.gravity_torques(q)[1])


def test_bad_inputs_are_refused(model: RobotModel) -> None:
    with pytest.raises(RobotError, match=r"shape \(7,\)"):
        model.tool_pose(np.zeros(6))
    with pytest.raises(UnknownFrameError, match="tool_changer_face"):
        model.frame_transform(model.home, "panda_hand")
    with pytest.raises(RobotError, match="wrench"):
        model.rnea(model.home, np.zeros(7), np.zeros(7), np.zeros(3))
    with pytest.raises(ValueError, match="finite|NaN"):
        model.gravity_torques([np.nan] * 7)
