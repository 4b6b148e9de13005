"""Named views of the tuples PyBullet returns; the only place their field order is written.

Wrap a raw result once, e.g. ``JointInfo.of(p.getJointInfo(body, j, physicsClientId=cid))``, and
use names afterwards. Quaternions stay in PyBullet's ``(x, y, z, w)`` order here (fields end in
``_xyzw``); convert with :mod:`sim.conventions`.

API
---
``JointInfo.of(raw)`` (getJointInfo), ``JointState.of(raw)`` (getJointState / items of
getJointStates), ``LinkState.of(raw)`` (getLinkState), ``DynamicsInfo.of(raw)`` (getDynamicsInfo).
``JOINT_TYPE_NAMES``: PyBullet joint type code -> name.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

JOINT_TYPE_NAMES = {0: "revolute", 1: "prismatic", 2: "spherical", 3: "planar", 4: "fixed"}
"""PyBullet joint type codes (JOINT_REVOLUTE = 0, ..., JOINT_FIXED = 4)."""


class JointInfo(NamedTuple):
    """``getJointInfo``: static description of joint ``joint_index`` (its child is that link)."""

    joint_index: int
    name: str
    type: int
    q_index: int
    u_index: int
    flags: int
    damping: float
    friction: float
    lower_limit: float
    upper_limit: float
    max_force: float
    max_velocity: float
    link_name: str
    axis: tuple[float, float, float]
    parent_frame_position: tuple[float, float, float]
    parent_frame_orientation_xyzw: tuple[float, float, float, float]
    parent_index: int

    @classmethod
    def of(cls, raw: Sequence[Any]) -> JointInfo:
        """Name the 17 fields; byte strings are decoded to ``str``."""
        fields = list(raw[:17])
        fields[1] = fields[1].decode() if isinstance(fields[1], bytes) else fields[1]
        fields[12] = fields[12].decode() if isinstance(fields[12], bytes) else fields[12]
        return cls(*fields)


class JointState(NamedTuple):
    """``getJointState``: position (rad), velocity (rad/s), reaction wrench, motor torque (Nm).

    ``applied_motor_torque`` is what the position/velocity motor applied in the last step; PyBullet
    reports 0 for torques set with ``TORQUE_CONTROL``.
    """

    position: float
    velocity: float
    reaction_wrench: tuple[float, float, float, float, float, float]
    applied_motor_torque: float

    @classmethod
    def of(cls, raw: Sequence[Any]) -> JointState:
        """Name the 4 fields."""
        return cls(*raw[:4])


class LinkState(NamedTuple):
    """``getLinkState``: world poses of a link's COM and of its URDF link frame.

    The link frame (``link_frame_*``) is the URDF frame of the link (the joint frame); the COM
    frame is the principal inertial frame. Velocities are present only with
    ``computeLinkVelocity=1`` (else ``None``).
    """

    com_position: tuple[float, float, float]
    com_orientation_xyzw: tuple[float, float, float, float]
    inertial_frame_position: tuple[float, float, float]
    inertial_frame_orientation_xyzw: tuple[float, float, float, float]
    link_frame_position: tuple[float, float, float]
    link_frame_orientation_xyzw: tuple[float, float, float, float]
    linear_velocity: tuple[float, float, float] | None
    angular_velocity: tuple[float, float, float] | None

    @classmethod
    def of(cls, raw: Sequence[Any]) -> LinkState:
        """Name the 6 or 8 fields."""
        fields = list(raw[:8]) + [None] * (8 - min(len(raw), 8))
        return cls(*fields)


class DynamicsInfo(NamedTuple):
    """``getDynamicsInfo``: mass (kg), friction, principal inertia and its frame, contact data."""

    mass: float
    lateral_friction: float
    local_inertia_diagonal: tuple[float, float, float]
    local_inertial_position: tuple[float, float, float]
    local_inertial_orientation_xyzw: tuple[float, float, float, float]
    restitution: float
    rolling_friction: float
    spinning_friction: float
    contact_damping: float
    contact_stiffness: float
    body_type: int
    collision_margin: float

    @classmethod
    def of(cls, raw: Sequence[Any]) -> DynamicsInfo:
        """Name the 12 fields."""
        return cls(*raw[:12])
