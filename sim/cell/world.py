"""The PyBullet world of the simulated cell: one DIRECT client, its parameters and bodies.

One :class:`BulletWorld` per cell and per process (clients are not picklable; ecosystem notes
section 6). Every PyBullet call passes ``physicsClientId``. Quaternions cross to PyBullet only
through :mod:`sim.conventions`; returned tuples are named with :mod:`sim.bullet_fields`.

Collisions: scenery, passive parts and the robot are put in collision group 0 with mask 0, so
Bullet computes no contacts at all (the cell's motions are planned clear of the scenery; the
``collision`` fault stands in for a contact). This keeps a dynamic step at ~40-60 us.
"""

from __future__ import annotations

import weakref
from pathlib import Path
from types import TracebackType

import numpy as np
import pybullet as p
from numpy.typing import ArrayLike, NDArray

from sim.bullet_fields import DynamicsInfo, LinkState
from sim.conventions import (
    bullet_from_pose7,
    pose7_from_bullet,
    pose7_from_transform,
    transform_from_pose7,
)

FloatArray = NDArray[np.float64]
Rgba = tuple[float, float, float, float]


def _disconnect(client_id: int) -> None:
    if p.isConnected(physicsClientId=client_id):
        p.disconnect(physicsClientId=client_id)


class BulletWorld:
    """A DIRECT PyBullet client with a fixed time step; a context manager that disconnects.

    Parameters
    ----------
    time_step : float
        Fixed physics step (s).
    solver_iterations : int
        Constraint solver iterations per step.
    """

    def __init__(self, time_step: float, solver_iterations: int) -> None:
        self.client_id = int(p.connect(p.DIRECT))
        self.time_step = float(time_step)
        self._finalizer = weakref.finalize(self, _disconnect, self.client_id)
        cid = self.client_id
        p.setGravity(0.0, 0.0, -9.81, physicsClientId=cid)
        p.setPhysicsEngineParameter(fixedTimeStep=self.time_step,
                                    numSolverIterations=int(solver_iterations), numSubSteps=0,
                                    deterministicOverlappingPairs=1, erp=0.8, physicsClientId=cid)
        self.n_steps = 0

    # ------------------------------------------------------------- lifetime
    def close(self) -> None:
        """Disconnect the client (idempotent)."""
        self._finalizer()

    def __enter__(self) -> BulletWorld:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    @property
    def connected(self) -> bool:
        """True until :meth:`close`."""
        return bool(self._finalizer.alive)

    # -------------------------------------------------------------- stepping
    def step(self) -> None:
        """One physics step of :attr:`time_step`."""
        p.stepSimulation(physicsClientId=self.client_id)
        self.n_steps += 1

    # ---------------------------------------------------------------- bodies
    def no_contacts(self, body: int) -> None:
        """Put every link of ``body`` in collision group 0 with mask 0 (no contacts)."""
        cid = self.client_id
        for link in range(-1, p.getNumJoints(body, physicsClientId=cid)):
            p.setCollisionFilterGroupMask(body, link, 0, 0, physicsClientId=cid)

    def load_urdf(self, path: str | Path, pose: ArrayLike, *, fixed: bool = True) -> int:
        """Load a URDF file at world ``pose`` (7,) with inertias from the file; no contacts."""
        pos, orn = bullet_from_pose7(np.asarray(pose, dtype=np.float64))
        body = int(p.loadURDF(str(path), basePosition=pos, baseOrientation=orn,
                              useFixedBase=fixed, flags=p.URDF_USE_INERTIA_FROM_FILE,
                              physicsClientId=self.client_id))
        for link in range(-1, p.getNumJoints(body, physicsClientId=self.client_id)):
            p.changeDynamics(body, link, linearDamping=0.0, angularDamping=0.0,
                             physicsClientId=self.client_id)
        self.no_contacts(body)
        return body

    def _visual(self, shape: int, size: tuple[float, ...], rgba: Rgba, mesh: str | None,
                offset: tuple[float, float, float]) -> int:
        cid = self.client_id
        off = list(offset)
        if shape == p.GEOM_BOX:
            return int(p.createVisualShape(shape, halfExtents=list(size), rgbaColor=rgba,
                                           visualFramePosition=off, physicsClientId=cid))
        if shape == p.GEOM_CYLINDER:
            return int(p.createVisualShape(shape, radius=size[0], length=size[1],
                                           rgbaColor=rgba, visualFramePosition=off,
                                           physicsClientId=cid))
        if shape == p.GEOM_SPHERE:
            return int(p.createVisualShape(shape, radius=size[0], rgbaColor=rgba,
                                           visualFramePosition=off, physicsClientId=cid))
        return int(p.createVisualShape(p.GEOM_MESH, fileName=str(mesh), meshScale=[1, 1, 1],
                                       rgbaColor=rgba, visualFramePosition=off,
                                       physicsClientId=cid))

    def _collision(self, shape: int, size: tuple[float, ...],
                   offset: tuple[float, float, float]) -> int:
        cid = self.client_id
        off = list(offset)
        if shape == p.GEOM_BOX:
            return int(p.createCollisionShape(shape, halfExtents=list(size),
                                              collisionFramePosition=off, physicsClientId=cid))
        if shape == p.GEOM_CYLINDER:
            return int(p.createCollisionShape(shape, radius=size[0], height=size[1],
                                              collisionFramePosition=off, physicsClientId=cid))
        return int(p.createCollisionShape(p.GEOM_SPHERE, radius=size[0],
                                          collisionFramePosition=off, physicsClientId=cid))

    def body(self, kind: str, size: tuple[float, ...], pose: ArrayLike, rgba: Rgba, *,
             mass: float = 0.0, mesh: str | None = None,
             offset: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> int:
        """A single-link body: ``kind`` ``box`` (half extents), ``cylinder`` (radius, length),
        ``sphere`` (radius) or ``mesh`` (file); dynamic when ``mass > 0`` (no contacts).

        The body frame is at ``pose`` (7,); the shape's centre is ``offset`` (m) in that frame.
        """
        shape = {"box": p.GEOM_BOX, "cylinder": p.GEOM_CYLINDER, "sphere": p.GEOM_SPHERE,
                 "mesh": p.GEOM_MESH}[kind]
        pos, orn = bullet_from_pose7(np.asarray(pose, dtype=np.float64))
        vis = self._visual(shape, size, rgba, mesh, offset)
        col = self._collision(shape, size, offset) if mass > 0.0 and kind != "mesh" else -1
        body = int(p.createMultiBody(baseMass=mass, baseCollisionShapeIndex=col,
                                     baseVisualShapeIndex=vis, basePosition=pos,
                                     baseOrientation=orn, physicsClientId=self.client_id))
        if mass > 0.0:
            p.changeDynamics(body, -1, linearDamping=0.0, angularDamping=0.0,
                             physicsClientId=self.client_id)
        self.no_contacts(body)
        return body

    # ----------------------------------------------------------------- poses
    def base_pose(self, body: int) -> FloatArray:
        """World pose (7,) of the base COM frame of ``body`` (single-link bodies: its frame)."""
        pos, orn = p.getBasePositionAndOrientation(body, physicsClientId=self.client_id)
        return pose7_from_bullet(pos, orn)

    def base_transform(self, body: int) -> FloatArray:
        """(4, 4) world transform of the base COM frame of ``body`` (fast path: PyBullet's own
        quaternion-to-matrix, no reordering)."""
        pos, orn = p.getBasePositionAndOrientation(body, physicsClientId=self.client_id)
        T = np.eye(4)
        T[:3, :3] = np.reshape(p.getMatrixFromQuaternion(orn, physicsClientId=self.client_id),
                               (3, 3))
        T[:3, 3] = pos
        return T

    def link_transform(self, body: int, link: int) -> FloatArray:
        """(4, 4) world transform of the URDF frame of ``link`` (>= 0), fast path."""
        st = LinkState.of(p.getLinkState(body, link, computeForwardKinematics=1,
                                         physicsClientId=self.client_id))
        T = np.eye(4)
        T[:3, :3] = np.reshape(p.getMatrixFromQuaternion(st.link_frame_orientation_xyzw,
                                                         physicsClientId=self.client_id), (3, 3))
        T[:3, 3] = st.link_frame_position
        return T

    def reset_joints(self, body: int, joints: list[int], q: FloatArray,
                     qd: FloatArray | None = None) -> None:
        """Teleport ``joints`` of ``body`` to ``q`` (rad) with velocities ``qd`` in one call."""
        vel = [[0.0]] * len(joints) if qd is None else [[float(v)] for v in qd]
        p.resetJointStatesMultiDof(body, joints, targetValues=[[float(v)] for v in q],
                                   targetVelocities=vel, physicsClientId=self.client_id)

    def compose(self, a2w: ArrayLike, b2a: ArrayLike) -> FloatArray:
        """Pose (7,) of ``a2w * b2a`` with PyBullet's transform arithmetic (fast path)."""
        pa, qa = bullet_from_pose7(np.asarray(a2w, dtype=np.float64))
        pb, qb = bullet_from_pose7(np.asarray(b2a, dtype=np.float64))
        pos, orn = p.multiplyTransforms(pa, qa, pb, qb, physicsClientId=self.client_id)
        return pose7_from_bullet(pos, orn)

    def link_pose(self, body: int, link: int) -> FloatArray:
        """World pose (7,) of the URDF frame of ``link`` (>= 0)."""
        st = LinkState.of(p.getLinkState(body, link, computeForwardKinematics=1,
                                         physicsClientId=self.client_id))
        return pose7_from_bullet(st.link_frame_position, st.link_frame_orientation_xyzw)

    def set_base_pose(self, body: int, pose: ArrayLike) -> None:
        """Teleport the base of ``body`` to world ``pose`` (7,), zero velocity."""
        pos, orn = bullet_from_pose7(np.asarray(pose, dtype=np.float64))
        cid = self.client_id
        p.resetBasePositionAndOrientation(body, pos, orn, physicsClientId=cid)
        p.resetBaseVelocity(body, [0, 0, 0], [0, 0, 0], physicsClientId=cid)

    def com2world(self, body: int, link: int) -> FloatArray:
        """(4, 4) world transform of the COM (inertial) frame of ``link`` (-1: base).

        ``createConstraint`` frames are relative to this frame, not to the URDF link frame.
        """
        if link == -1:
            return transform_from_pose7(self.base_pose(body))
        st = LinkState.of(p.getLinkState(body, link, computeForwardKinematics=1,
                                         physicsClientId=self.client_id))
        return transform_from_pose7(pose7_from_bullet(st.com_position, st.com_orientation_xyzw))

    def link_frame2world(self, body: int, link: int) -> FloatArray:
        """(4, 4) world transform of the URDF frame of ``link`` (-1: base link frame)."""
        if link == -1:
            info = DynamicsInfo.of(p.getDynamicsInfo(body, -1, physicsClientId=self.client_id))
            com2link = transform_from_pose7(pose7_from_bullet(
                info.local_inertial_position, info.local_inertial_orientation_xyzw))
            return self.com2world(body, -1) @ np.linalg.inv(com2link)
        st = LinkState.of(p.getLinkState(body, link, computeForwardKinematics=1,
                                         physicsClientId=self.client_id))
        return transform_from_pose7(pose7_from_bullet(st.link_frame_position,
                                                      st.link_frame_orientation_xyzw))

    # ----------------------------------------------------------- constraints
    def fix(self, parent: tuple[int, int], child: tuple[int, int] | None,
            frame2world: FloatArray, max_force: float) -> int:
        """A ``JOINT_FIXED`` constraint holding ``parent`` (body, link) and ``child`` (body,
        link; None = the world) together at the world frame ``frame2world`` (4, 4), as they are
        now; ``max_force`` caps it (N)."""
        cid = self.client_id
        pf = np.linalg.inv(self.com2world(*parent)) @ frame2world
        if child is None:
            cb, cl, cf = -1, -1, frame2world
        else:
            cb, cl = child
            cf = np.linalg.inv(self.com2world(*child)) @ frame2world
        ppos, porn = bullet_from_pose7(pose7_from_transform(pf))
        cpos, corn = bullet_from_pose7(pose7_from_transform(cf))
        c = int(p.createConstraint(parent[0], parent[1], cb, cl, p.JOINT_FIXED, [0, 0, 0],
                                   ppos, cpos, parentFrameOrientation=porn,
                                   childFrameOrientation=corn, physicsClientId=cid))
        p.changeConstraint(c, maxForce=float(max_force), erp=0.8, physicsClientId=cid)
        return c

    def remove_constraint(self, constraint: int) -> None:
        """Delete a constraint."""
        p.removeConstraint(constraint, physicsClientId=self.client_id)

    def constraint_force(self, constraint: int) -> float:
        """Norm of the constraint's applied force in the last step (N)."""
        f = p.getConstraintState(constraint, physicsClientId=self.client_id)
        return float(np.linalg.norm(np.asarray(f[:3], dtype=np.float64)))
