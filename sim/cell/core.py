"""The simulated cell's core: the world and scene, the arm, time, events, faults, the parts.

What the core holds
-------------------
* the PyBullet world (:class:`~sim.cell.world.BulletWorld`) and the scene's bodies;
* the arm: the robot body and its model (:class:`~sim.robot.model.RobotModel`, limits, IK),
  the motion it runs (:class:`~sim.cell.motion.ArmMotion`), the tools' timed actions, the
  modes (gravity compensation, protective stop), its motors and its per-step limits;
* cell time, the device events and the armed faults;
* the part models (:class:`~sim.cell.parts.PartRegistry`): rail, table, hexapods, the tool
  changer's latch, the tool rack, the trolleys, each owning its state, constraints and checks;
* the housings (:class:`~sim.cell.housings.Housings`) and the current workpiece.

Time passes only in :meth:`sim.cell.stepper.Stepper.advance` (the design of the two stepping
modes is there); the devices (:mod:`sim.cell.devices`) are thin views on the core and the
part models, and call :mod:`engine.interlocks` before every action.

Cartesian paths are turned into joint knots every 40 ms by IK with null-space joint-limit
avoidance (:mod:`sim.cell.pathik`) once, when the motion starts.
"""

from __future__ import annotations

from contextlib import AbstractContextManager
from typing import Any

import numpy as np
import pybullet as p
from numpy.typing import NDArray

from engine.errors import DeviceError, ProtectiveStop
from engine.events import DeviceEvent, Level
from engine.interlocks import ARM, Attachment, RefusalTally, recorded_refusals
from engine.ports import ArmState
from sim.conventions import pose7_from_transform
from sim.robot.errors import IKError
from sim.robot.model import RobotModel

from .config import CellConfig, vector
from .faults import FaultBook
from .housings import Housings
from .motion import ArmMotion, TimedMotion
from .parts import PartRegistry, Stop, build_parts
from .pathik import PathIKError, track_path
from .scene import Scene, build_scene
from .world import BulletWorld

FloatArray = NDArray[np.float64]

#: Motor torque cap as a multiple of the datasheet effort (the check trips at 1x).
MOTOR_HEADROOM = 1.5
#: Gains of PyBullet's position motors (velocity error = kp (q* - q) / h + kd (qd* - qd)).
POSITION_GAIN = 1.0
VELOCITY_GAIN = 1.0
#: Spacing of the IK knots of a Cartesian trajectory [s].
IK_KNOT_SPACING = 0.04

__all__ = ["IK_KNOT_SPACING", "MOTOR_HEADROOM", "POSITION_GAIN", "VELOCITY_GAIN", "CellCore"]


class CellCore:
    """World, scene, arm, time, events, faults and the part registry (module docstring).

    Parameters
    ----------
    cfg : CellConfig
    seed : int
        Seeds the IK restarts.
    """

    def __init__(self, cfg: CellConfig, seed: int = 0) -> None:
        self.cfg = cfg
        self.seed = int(seed)
        self.world = BulletWorld(cfg.physics.time_step, cfg.physics.solver_iterations)
        self.cid = self.world.client_id
        self.scene: Scene = build_scene(self.world, cfg)
        self.robot = self.scene.robot
        #: PyBullet joint indices of the 7 arm joints (the carriage joint comes first).
        self.arm_joints = [int(j) for j in self.robot.joint_indices]
        self._base_link = self.robot.link_index("panda_link0")
        self._tool_link = self.robot.link_index(self.robot.tool_link)
        self.model = RobotModel("tool_changer")
        lim = self.model.limits
        self.lower, self.upper = lim.lower, lim.upper
        self.vmax, self.effort = lim.velocity, lim.effort
        self.motor_forces = self.effort * MOTOR_HEADROOM
        self._forces = self.motor_forces.tolist()
        self._kp = [POSITION_GAIN] * 7
        self._kd = [VELOCITY_GAIN] * 7
        self.time = 0.0
        self.events: list[DeviceEvent] = []
        self.nudge_refusals = RefusalTally()   # refused guiding nudges (devices/guiding.py)
        self.faults = FaultBook()
        # --- the arm
        self.motion: ArmMotion | None = None
        self.timed: list[TimedMotion] = []
        self.gravity_comp = False
        self.pstop = ""
        self.qd_kin = np.zeros(7)
        self.qdd_kin = np.zeros(7)
        self.last_tau = np.zeros(7)
        # --- the parts
        self.parts: PartRegistry = build_parts(self.world, self.scene, cfg)
        self.latch = self.parts.latch
        self.rack = self.parts.rack
        self.housings = Housings(self.world, self.scene, cfg)
        self.parts.rail.set_position(self.parts.rail.hold)
        self.parts.table.set_angle(self.parts.table.hold)
        for h in self.parts.hexapods.values():
            h.engage()
        self.robot.reset_joints(vector(cfg.section("robot")["home"], "robot.home", 7))
        self.housings.place()

    # ================================================================ basics
    def emit(self, device: str, kind: str, message: str, level: Level = "info", /,
             **data: Any) -> None:
        """Record a device event."""
        self.events.append(DeviceEvent(self.time, device, kind, message, level, dict(data)))

    def refusals(self) -> AbstractContextManager[None]:
        """Record an interlock refusal raised inside the block as a device event, re-raise."""
        return recorded_refusals(self.emit)

    @property
    def moving(self) -> bool:
        """True while an arm motion runs."""
        return self.motion is not None and self.motion.running

    def attachment(self) -> Attachment:
        """What the tool changer holds now, as the interlocks see it."""
        return self.latch.attachment()

    @property
    def dynamic(self) -> bool:
        """True when a latched passive part is free (full dynamics, :mod:`sim.cell.stepper`);
        read every physics step."""
        return self.latch.dynamic

    @property
    def stepping_dynamic(self) -> bool:
        """True when time advances by physics steps: :attr:`dynamic`, or always with
        ``physics.kinematic_free_space: false`` (for comparison and validation)."""
        return self.latch.dynamic or not self.cfg.physics.kinematic_free_space

    # ============================================================== the arm
    def arm_state(self) -> ArmState:
        """The arm's port state (velocities and torques as :meth:`arm_tau` explains)."""
        q, qd = self.robot.joint_states()
        if not self.stepping_dynamic:
            qd = self.qd_kin.copy()
        return ArmState(q=q, qd=qd, tau=self.arm_tau(), tool_pose=self.robot.tool_pose(),
                        gravity_compensation=self.gravity_comp, moving=self.moving,
                        protective_stop=self.pstop)

    def arm_tau(self) -> FloatArray:
        """Joint torques (7,) N m: measured (dynamic) or RNEA of the commanded motion."""
        if self.stepping_dynamic:
            return np.asarray(self.last_tau, dtype=np.float64)
        q, _ = self.robot.joint_states()
        return self.model.rnea(q, self.qd_kin, self.qdd_kin)

    def reset_arm(self, q: FloatArray, qd: FloatArray | None = None) -> None:
        """Teleport the arm joints (kinematic playback; one PyBullet call)."""
        self.world.reset_joints(self.robot.body_id, self.arm_joints, q, qd)

    def arm_targets(self, q: FloatArray, qd: FloatArray) -> None:
        """Joint position + velocity targets of the arm motors (torques capped)."""
        p.setJointMotorControlArray(self.robot.body_id, self.arm_joints,
                                    p.POSITION_CONTROL, targetPositions=q.tolist(),
                                    targetVelocities=qd.tolist(), forces=self._forces,
                                    positionGains=self._kp, velocityGains=self._kd,
                                    physicsClientId=self.cid)

    def base2world(self) -> FloatArray:
        """(4, 4) world pose of the robot base ``panda_link0`` (on the carriage)."""
        return self.world.link_transform(self.robot.body_id, self._base_link)

    def tool2world(self) -> FloatArray:
        """(4, 4) world pose of the tool frame (tool-changer mating face)."""
        return self.world.link_transform(self.robot.body_id, self._tool_link)

    def follow_attachments(self) -> None:
        """Move the mounted tool and the held part with the tool frame (kinematic)."""
        self.rack.follow()

    def arm_limit_stop(self, qd: FloatArray, tau: FloatArray) -> Stop | None:
        """Joint torques ``tau`` (7,) [N m] and velocities ``qd`` (7,) [rad/s] measured after
        a physics step against the datasheet limits; a :class:`~sim.cell.parts.Stop` when one
        is exceeded."""
        over = np.abs(tau) - self.effort
        if over.max() > 0.0:
            k = int(np.argmax(over))
            return Stop(f"torque limit: joint {k + 1} reached |tau| = {abs(tau[k]):.1f} N m > "
                        f"{self.effort[k]:.1f} N m; slow the motion down", ARM,
                        {"joint": k + 1, "tau": float(tau[k]), "limit": float(self.effort[k])})
        vover = np.abs(qd) - self.vmax
        if vover.max() > 0.0:
            k = int(np.argmax(vover))
            return Stop(f"velocity limit: joint {k + 1} at {abs(qd[k]):.2f} rad/s > "
                        f"{self.vmax[k]:.2f} rad/s", ARM, {"joint": k + 1})
        return None

    # ================================================================= IK
    def ik(self, target2world: FloatArray, q_seed: FloatArray,
           base2world: FloatArray | None = None) -> FloatArray:
        """Joint positions (7,) putting the tool frame at ``target2world`` (raises IKError)."""
        b2w = self.base2world() if base2world is None else base2world
        target2base = np.linalg.inv(b2w) @ target2world
        try:
            return self.model.inverse_kinematics(target2base, q_seed)
        except IKError:
            return self.model.inverse_kinematics(target2base, q_seed, restarts=8,
                                                 rng=np.random.default_rng(self.seed))

    def ik_path(self, poses2world: FloatArray, q_seed: FloatArray,
                base2world: FloatArray) -> FloatArray:
        """IK of (K, 4, 4) tool-frame targets along a path (:mod:`sim.cell.pathik`); (K, 7)."""
        targets = np.linalg.inv(base2world)[None] @ poses2world
        try:
            return track_path(self.model, targets, q_seed)
        except PathIKError as exc:
            where = pose7_from_transform(poses2world[exc.knot])[:3].round(3).tolist()
            raise DeviceError(f"arm: the Cartesian path leaves the arm's reach at {where} m "
                              f"({exc}); go round through another waypoint", device=ARM) from None

    # ============================================================ motors
    def configure_motors(self) -> None:
        """Set the motors from the brake states (before dynamic steps): the parts' brake or
        friction motors (:meth:`~sim.cell.parts.BrakedPart.configure_motor`) and the arm
        holding where it is."""
        self.parts.configure_motors()
        q, _ = self.robot.joint_states()
        self.arm_targets(q, np.zeros(7))

    # ============================================================ stopping
    def engage_all_brakes(self) -> None:
        """Safe state after a stop: engage every brake and plunger that can be engaged."""
        self.parts.engage_safe()
        self.configure_motors()

    def protective_stop(self, reason: str, device: str = ARM, **data: Any) -> None:
        """Stop the arm (motion FAILS), hold, engage the brakes; record why."""
        self.pstop = reason
        m = self.motion
        if m is not None and m.running:
            m.fail(ProtectiveStop(reason, device=device))
        self.qd_kin = np.zeros(7)
        self.engage_all_brakes()
        self.emit(device, "protective_stop", reason, "error", **data)

    def hold(self) -> None:
        """Hold the current configuration (after stop/cancel)."""
        self.qd_kin = np.zeros(7)
        if self.stepping_dynamic:
            q, _ = self.robot.joint_states()
            self.arm_targets(q, np.zeros(7))
