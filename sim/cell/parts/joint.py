"""The PyBullet joint of a passive part that brakes or plungers hold (the rail carriage, the
table axis).

Engaged, a position motor holds the joint at the held value, capped at the holding force or
torque, so a stronger push slips (and the part's after-step check reports a drag); released,
only friction acts (a velocity motor with target 0 capped at the friction).
"""

from __future__ import annotations

import pybullet as p

from sim.bullet_fields import JointState

#: Gain of the holding position motor (velocity error = kp (x* - x) / h).
HOLD_GAIN = 1.0


class HeldJoint:
    """One joint of ``body`` in the PyBullet client ``client_id``.

    Parameters
    ----------
    client_id, body, joint : int
    hold_force : float
        Holding force [N] or torque [N m] of the engaged brakes or plungers.
    friction : float
        Friction of the released joint [N or N m].
    """

    def __init__(self, client_id: int, body: int, joint: int, *, hold_force: float,
                 friction: float) -> None:
        self._cid = client_id
        self.body = body
        self.joint = joint
        self.hold_force = hold_force
        self.friction = friction

    def read(self) -> float:
        """The joint's position [m or rad]."""
        raw = p.getJointState(self.body, self.joint, physicsClientId=self._cid)
        return float(JointState.of(raw).position)

    def teleport(self, value: float) -> None:
        """Put the joint at ``value`` at rest (kinematic)."""
        p.resetJointState(self.body, self.joint, float(value), 0.0, physicsClientId=self._cid)

    def configure_motor(self, engaged: bool, hold: float) -> None:
        """The holding motor at ``hold`` (engaged) or the friction motor (released)."""
        if engaged:
            p.setJointMotorControl2(self.body, self.joint, p.POSITION_CONTROL,
                                    targetPosition=hold, targetVelocity=0.0,
                                    force=self.hold_force, positionGain=HOLD_GAIN,
                                    physicsClientId=self._cid)
        else:
            p.setJointMotorControl2(self.body, self.joint, p.VELOCITY_CONTROL,
                                    targetVelocity=0.0, force=self.friction,
                                    physicsClientId=self._cid)
