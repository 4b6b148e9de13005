"""The project's Panda URDF loaded into a PyBullet client, with named joints and links.

Every PyBullet call passes ``physicsClientId``. The URDF string of
:func:`~sim.robot.urdf.panda_urdf` is written into a private temporary directory (or a directory
the caller owns), loaded with ``URDF_USE_INERTIA_FROM_FILE`` (so Bullet uses the Gaz et al.
inertials, not ones computed from the collision shapes) and the file is removed again (the URDF
has no meshes, so nothing refers to it after loading). After loading, Bullet's default link
damping (0.04) is set to zero, so free dynamics match Pinocchio's RNEA; PyBullet's default
velocity motors stay on (holding the arm) until a control mode is chosen.

Link-frame poses read back from Bullet agree with Pinocchio to ~1e-7 m / rad (Bullet stores each
link's principal inertial frame and reconstructs the URDF frame from it).

API
---
``load_panda(client_id, base_pose=IDENTITY_POSE, *, tool="tool_changer", fixed_base=True,
self_collision=False, urdf_dir=None) -> BulletRobot``

``BulletRobot``: ``client_id``, ``body_id``, ``joint_names`` (7), ``joint_indices`` (7,) int,
``link_indices`` (name -> PyBullet link index; base = -1), ``flange_link``, ``tool_link``.
``joint_positions()``, ``joint_velocities()``, ``joint_states() -> (q, qd)``,
``reset_joints(q, qd=None)``; ``set_position_targets(q, qd=None, *, forces=None,
position_gain=None, velocity_gain=None)``, ``set_velocity_targets(qd, *, forces=None)``,
``set_torques(tau)`` (switches the motors off first time), ``applied_torques() -> (7,)`` (the
torques commanded by ``set_torques``, or PyBullet's motor torques under position/velocity
control); ``link_pose(name) -> (7,)`` world pose [x,y,z,qw,qx,qy,qz] of a URDF link frame,
``flange_pose()``, ``tool_pose()``, ``base_pose()``, ``inverse_dynamics(q, qd, qdd) -> (7,)``
(PyBullet's ``calculateInverseDynamics``, fixed base only).
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Literal

import numpy as np
import pybullet as p
from numpy.typing import ArrayLike, NDArray

from ..bullet_fields import DynamicsInfo, JointInfo, JointState, LinkState
from ..conventions import bullet_from_pose7, pose7_from_bullet
from .errors import RobotError, UnknownFrameError
from .params import N_JOINTS, panda_params
from .urdf import BASE_LINK, FLANGE_LINK, Tool, tool_frame_name, write_panda_urdf

FloatArray = NDArray[np.float64]

IDENTITY_POSE = (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)
"""``[x, y, z, qw, qx, qy, qz]`` of the identity."""

ControlMode = Literal["position", "velocity", "torque"]


def _joint_vector(a: ArrayLike, name: str) -> FloatArray:
    arr = np.asarray(a, dtype=np.float64)
    if arr.shape != (N_JOINTS,) or not np.all(np.isfinite(arr)):
        raise RobotError(f"Expected {name} as {N_JOINTS} finite numbers, got shape {arr.shape}"
                         f" (finite: {bool(np.all(np.isfinite(arr)))})")
    return arr


class BulletRobot:
    """Handle on a loaded Panda body; create with :func:`load_panda`.

    Parameters
    ----------
    client_id : int
        PyBullet physics client.
    body_id : int
        The Panda's body unique id.
    tool : {"tool_changer", None}
        What the URDF carries on the flange (decides :attr:`tool_link`).
    """

    def __init__(self, client_id: int, body_id: int, tool: Tool) -> None:
        self.client_id = client_id
        self.body_id = body_id
        infos = [JointInfo.of(p.getJointInfo(body_id, j, physicsClientId=client_id))
                 for j in range(p.getNumJoints(body_id, physicsClientId=client_id))]
        self.joint_names: tuple[str, ...] = panda_params().joint_names
        by_name = {info.name: info.joint_index for info in infos}
        self.joint_indices = np.array([by_name[n] for n in self.joint_names], dtype=np.int64)
        self._joint_list = [int(j) for j in self.joint_indices]
        #: PyBullet link index of every URDF link (link i is the child of joint i; base = -1).
        self.link_indices: dict[str, int] = {BASE_LINK: -1} | {i.link_name: i.joint_index
                                                                for i in infos}
        self.flange_link = FLANGE_LINK
        self.tool_link = tool_frame_name(tool)
        self._mode: ControlMode = "velocity"
        self._commanded = np.zeros(N_JOINTS)

    # ---------------------------------------------------------------- state
    def _states(self) -> list[JointState]:
        raw = p.getJointStates(self.body_id, self._joint_list, physicsClientId=self.client_id)
        return [JointState.of(r) for r in raw]

    def joint_states(self) -> tuple[FloatArray, FloatArray]:
        """Joint positions (rad) and velocities (rad/s), each (7,)."""
        states = self._states()
        return (np.array([s.position for s in states]), np.array([s.velocity for s in states]))

    def joint_positions(self) -> FloatArray:
        """Joint positions, (7,) rad."""
        return self.joint_states()[0]

    def joint_velocities(self) -> FloatArray:
        """Joint velocities, (7,) rad/s."""
        return self.joint_states()[1]

    def reset_joints(self, q: ArrayLike, qd: ArrayLike | None = None) -> None:
        """Teleport the joints to ``q`` (7,) rad with velocities ``qd`` (7,) rad/s (default 0)."""
        qa = _joint_vector(q, "q")
        qda = np.zeros(N_JOINTS) if qd is None else _joint_vector(qd, "qd")
        for j, qi, qdi in zip(self._joint_list, qa, qda, strict=True):
            p.resetJointState(self.body_id, j, float(qi), float(qdi),
                              physicsClientId=self.client_id)

    # -------------------------------------------------------------- control
    def set_position_targets(self, q: ArrayLike, qd: ArrayLike | None = None, *,
                             forces: ArrayLike | None = None, position_gain: float | None = None,
                             velocity_gain: float | None = None) -> None:
        """PD position control towards ``q`` (7,) rad, velocity targets ``qd`` (default 0).

        ``forces`` (7,) Nm caps the motor torques (default: the datasheet efforts).
        """
        qa = _joint_vector(q, "q")
        qda = np.zeros(N_JOINTS) if qd is None else _joint_vector(qd, "qd")
        f = panda_params().effort if forces is None else _joint_vector(forces, "forces")
        n = N_JOINTS
        kwargs = {}
        if position_gain is not None:
            kwargs["positionGains"] = [float(position_gain)] * n
        if velocity_gain is not None:
            kwargs["velocityGains"] = [float(velocity_gain)] * n
        p.setJointMotorControlArray(self.body_id, self._joint_list, p.POSITION_CONTROL,
                                    targetPositions=qa.tolist(), targetVelocities=qda.tolist(),
                                    forces=f.tolist(), physicsClientId=self.client_id, **kwargs)
        self._mode = "position"

    def set_velocity_targets(self, qd: ArrayLike, *, forces: ArrayLike | None = None) -> None:
        """Velocity control towards ``qd`` (7,) rad/s; ``forces`` (7,) Nm caps the torques."""
        qda = _joint_vector(qd, "qd")
        f = panda_params().effort if forces is None else _joint_vector(forces, "forces")
        p.setJointMotorControlArray(self.body_id, self._joint_list, p.VELOCITY_CONTROL,
                                    targetVelocities=qda.tolist(), forces=f.tolist(),
                                    physicsClientId=self.client_id)
        self._mode = "velocity"

    def set_torques(self, tau: ArrayLike) -> None:
        """Apply joint torques ``tau`` (7,) Nm during the next steps (torque control).

        The first call switches off PyBullet's default velocity motors (they would otherwise
        add their own torque). No clipping: check limits with ``RobotModel.check_limits``.
        """
        t = _joint_vector(tau, "tau")
        if self._mode != "torque":
            p.setJointMotorControlArray(self.body_id, self._joint_list, p.VELOCITY_CONTROL,
                                        forces=[0.0] * N_JOINTS, physicsClientId=self.client_id)
            self._mode = "torque"
        p.setJointMotorControlArray(self.body_id, self._joint_list, p.TORQUE_CONTROL,
                                    forces=t.tolist(), physicsClientId=self.client_id)
        self._commanded = t.copy()

    @property
    def control_mode(self) -> ControlMode:
        """The last control mode set (``"velocity"`` right after loading: PyBullet's motors)."""
        return self._mode

    def applied_torques(self) -> FloatArray:
        """Joint torques applied in the last step, (7,) Nm.

        Under torque control these are the torques of the last :meth:`set_torques` (PyBullet
        reports 0 for them); under position/velocity control, PyBullet's motor torques.
        """
        if self._mode == "torque":
            return self._commanded.copy()
        return np.array([s.applied_motor_torque for s in self._states()])

    # ---------------------------------------------------------------- poses
    def link_index(self, name: str) -> int:
        """PyBullet link index of URDF link ``name`` (base: -1)."""
        try:
            return self.link_indices[name]
        except KeyError:
            raise UnknownFrameError(f"Expected a link of the Panda body, one of "
                                    f"{tuple(self.link_indices)}, got {name!r}") from None

    def link_pose(self, name: str) -> FloatArray:
        """World pose of URDF link frame ``name`` as ``[x, y, z, qw, qx, qy, qz]``, (7,)."""
        index = self.link_index(name)
        if index == -1:
            return self.base_pose()
        state = LinkState.of(p.getLinkState(self.body_id, index, computeForwardKinematics=1,
                                            physicsClientId=self.client_id))
        return pose7_from_bullet(state.link_frame_position, state.link_frame_orientation_xyzw)

    def flange_pose(self) -> FloatArray:
        """World pose of the flange ``panda_link8``, (7,)."""
        return self.link_pose(self.flange_link)

    def tool_pose(self) -> FloatArray:
        """World pose of the tool frame (tool changer mating face), (7,)."""
        return self.link_pose(self.tool_link)

    def base_pose(self) -> FloatArray:
        """World pose of the base link frame ``panda_link0``, (7,).

        Bullet reports the base's principal inertial frame; this removes that offset and
        returns the URDF link frame.
        """
        pos, orn = p.getBasePositionAndOrientation(self.body_id, physicsClientId=self.client_id)
        dyn = DynamicsInfo.of(p.getDynamicsInfo(self.body_id, -1, physicsClientId=self.client_id))
        inv_pos, inv_orn = p.invertTransform(dyn.local_inertial_position,
                                             dyn.local_inertial_orientation_xyzw)
        frame_pos, frame_orn = p.multiplyTransforms(pos, orn, inv_pos, inv_orn)
        return pose7_from_bullet(frame_pos, frame_orn)

    def inverse_dynamics(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> FloatArray:
        """PyBullet's ``calculateInverseDynamics`` (fixed base), (7,) Nm.

        Uses the gravity set on the client (``setGravity``); for comparison with Pinocchio.
        """
        qa, qda, qdda = (_joint_vector(a, n).tolist() for a, n in
                         ((q, "q"), (qd, "qd"), (qdd, "qdd")))
        tau = p.calculateInverseDynamics(self.body_id, qa, qda, qdda,
                                         physicsClientId=self.client_id)
        return np.array(tau, dtype=np.float64)


def load_panda(client_id: int, base_pose: ArrayLike = IDENTITY_POSE, *,
               tool: Tool = "tool_changer", fixed_base: bool = True,
               self_collision: bool = False, urdf_dir: str | Path | None = None) -> BulletRobot:
    """Load the project's Panda into PyBullet client ``client_id``.

    Parameters
    ----------
    client_id : int
        A connected PyBullet client (DIRECT mode for the cell).
    base_pose : array-like, shape (7,)
        World pose of ``panda_link0`` as ``[x, y, z, qw, qx, qy, qz]``.
    tool : {"tool_changer", None}
        See :func:`~sim.robot.urdf.panda_urdf`.
    fixed_base : bool
        Fix the base in the world (False: free base, e.g. to bolt it onto a rail carriage with a
        constraint).
    self_collision : bool
        Enable self-collision between non-adjacent links (``URDF_USE_SELF_COLLISION`` with
        ``..._EXCLUDE_PARENT``).
    urdf_dir : path, optional
        Existing directory to write ``panda.urdf`` into (kept). Default: a private temporary
        directory, removed after loading.

    Returns
    -------
    BulletRobot
        Joints at zero velocity and at ``home`` (the "ready" pose).
    """
    base = np.asarray(base_pose, dtype=np.float64)
    if base.shape != (7,) or not np.all(np.isfinite(base)):
        raise RobotError(f"Expected base_pose as [x, y, z, qw, qx, qy, qz] (7 finite numbers), "
                         f"got shape {base.shape}")
    pos, orn = bullet_from_pose7(base)
    flags = p.URDF_USE_INERTIA_FROM_FILE
    if self_collision:
        flags |= p.URDF_USE_SELF_COLLISION | p.URDF_USE_SELF_COLLISION_EXCLUDE_PARENT

    def load(directory: str | Path) -> int:
        path = write_panda_urdf(directory, tool)
        return int(p.loadURDF(str(path), basePosition=pos, baseOrientation=orn,
                              useFixedBase=fixed_base, flags=flags,
                              physicsClientId=client_id))

    if urdf_dir is None:
        with tempfile.TemporaryDirectory(prefix="adaptive-cell-urdf-") as tmp:
            body = load(tmp)
    else:
        body = load(urdf_dir)
    for link in range(-1, p.getNumJoints(body, physicsClientId=client_id)):
        p.changeDynamics(body, link, linearDamping=0.0, angularDamping=0.0,
                         physicsClientId=client_id)
    robot = BulletRobot(client_id, body, tool)
    robot.reset_joints(panda_params().home)
    return robot
