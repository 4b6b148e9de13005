"""The simulated cell's state and its time stepping (the devices are thin views on this).

Time stepping
-------------
Time passes only in :meth:`CellCore.advance` (called by :class:`~sim.cell.clock.SimClock`).
Two modes, chosen at every advance:

* **kinematic** (the fast path): nothing passive is free, i.e. the tool changer holds nothing,
  a tool, or a part whose brakes/plungers are engaged (then the arm may not move at all,
  interlock 6). The arm is played back along its trajectory with ``resetJointState`` at the
  end of each advance (tools and held parts follow the tool frame); no physics step, since no
  contact is possible (the scene has no contacts) and nothing can fall. Torques reported are
  Pinocchio's RNEA of the commanded motion (model-based, like a robot's torque estimate).
* **dynamic**: the tool changer is latched onto a passive part whose brakes or plungers are
  released (rail carriage, table top, hexapod top plate). Full PyBullet dynamics at the fixed
  step ``physics.time_step`` (default 10 ms, 20 solver iterations, global ERP 0.8; chosen with
  the step study of ``bench/bench_sim.py``: the rail push ends within 0.2 mm of the 5 ms result
  at twice the speed). The arm's joint motors track the trajectory (position + velocity
  targets, gains 1.0/1.0, torques capped at 1.5x the datasheet so that the limit check sees an
  excess); the latch is a ``JOINT_FIXED`` constraint with ``latch.max_force``; the passive part
  moves only because the arm moves it; a motion ends when the joints settled on its last
  sample. After **every** physics step: joint torques and velocities against the datasheet
  limits, braked parts against their held position (drag), the released hexapod's leg lengths,
  joint angles and top rotation (:func:`sim.cell.stepping.check_hexapod`: an exact
  conservative bound per step, :func:`sim.hexapod.kinematics.limit_margins` whenever the bound
  could reach half the last margins), and the rail's end stops; any violation is a
  :class:`~engine.errors.ProtectiveStop` (the motion FAILS, the arm holds, the brakes engage).

Cartesian paths are turned into joint knots every 40 ms by IK with null-space joint-limit
avoidance (:mod:`sim.cell.pathik`) once, when the motion starts.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import pybullet as p
from numpy.typing import NDArray

from engine.errors import DeviceError, InterlockError, ProtectiveStop
from engine.events import DeviceEvent, Level
from engine.interlocks import (
    ARM,
    CHANGER,
    RAIL_ANCHOR,
    TABLE_HANDLE,
    Attachment,
    hexapod_part,
    index_at,
    nearest_index,
    rail_part,
    table_part,
)
from engine.ports import ArmState, TableState, ToolChangerState
from sim.bullet_fields import JointState
from sim.conventions import pose7_from_transform
from sim.robot.errors import IKError
from sim.robot.model import RobotModel

from . import stepping, visuals
from .config import CellConfig, vector
from .faults import FaultBook
from .motion import ArmMotion, TimedMotion
from .pathik import PathIKError, track_path
from .poses import alignment_error, rot_z, transform_from_euler, translation
from .scene import Scene, build_scene
from .state import HexapodModel, Telemetry
from .world import BulletWorld

FloatArray = NDArray[np.float64]

#: Motor torque cap as a multiple of the datasheet effort (the check trips at 1x).
MOTOR_HEADROOM = 1.5
#: Gains of PyBullet's position motors (velocity error = kp (q* - q) / h + kd (qd* - qd)).
POSITION_GAIN = 1.0
VELOCITY_GAIN = 1.0
#: Spacing of the IK knots of a Cartesian trajectory [s].
IK_KNOT_SPACING = 0.04

__all__ = ["ARM", "CHANGER", "IK_KNOT_SPACING", "MOTOR_HEADROOM", "POSITION_GAIN", "RAIL_ANCHOR",
           "TABLE_HANDLE", "VELOCITY_GAIN", "CellCore"]


class CellCore:
    """World, scene, device state and the stepping loop (see the module docstring)."""

    def __init__(self, cfg: CellConfig, seed: int = 0) -> None:
        self.cfg = cfg
        self.seed = int(seed)
        self.rng = np.random.default_rng(seed)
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
        self.faults = FaultBook()
        self.telemetry: Telemetry | None = None
        lt = cfg.section("latch")
        self.latch_tol = (float(lt["position_tolerance"]), float(lt["angle_tolerance"]))
        self.latch_force = float(lt["max_force"])
        rail = cfg.section("rail")
        self.rail_length = float(rail["length"])
        self.anchor2world = transform_from_euler(rail["anchor"])
        table = cfg.section("table")
        self.indices = [float(a) for a in table["indices"]]
        self.index_tol = float(table["index_tolerance"])
        self.handle2top = transform_from_euler(table["handle"])
        # --- device state
        self.motion: ArmMotion | None = None
        self.timed: list[TimedMotion] = []
        self.gravity_comp = False
        self.pstop = ""
        self.qd_kin = np.zeros(7)
        self.qdd_kin = np.zeros(7)
        self.locked = False
        self.air = True
        self.attached = ""
        self.latch_constraint: int | None = None
        self.rail_brakes = True
        self.rail_hold = float(rail["position"])
        self.table_plungers = True
        self.table_hold = self.indices[int(table["index"])]
        self.hexapods = {hb.name: HexapodModel(hb) for hb in self.scene.hexapods}
        self.tool_kind = {t.name: t.kind for t in cfg.tools}
        self.slot2world = {t.name: transform_from_euler(t.slot) for t in cfg.tools}
        self.tool_on_flange = ""
        self.gripper_holding = ""
        self.last_tau = np.zeros(7)
        self.workpiece = str(cfg.section("hexapods")["workpiece"])
        self._dynamic_configured = False
        self.set_rail(self.rail_hold)
        self.set_table(self.table_hold)
        for h in self.hexapods.values():
            self._brake_hexapod(h)
        self.robot.reset_joints(vector(cfg.section("robot")["home"], "robot.home", 7))
        self.place_housings()

    # ================================================================ basics
    def emit(self, device: str, kind: str, message: str, level: Level = "info", /,
             **data: Any) -> None:
        """Record a device event."""
        self.events.append(DeviceEvent(self.time, device, kind, message, level, dict(data)))

    @contextmanager
    def refusals(self) -> Iterator[None]:
        """Record an interlock refusal raised inside the block as a device event, re-raise."""
        try:
            yield
        except InterlockError as err:
            self.emit(err.device, "interlock", str(err), "warning")
            raise

    @property
    def moving(self) -> bool:
        """True while an arm motion runs."""
        return self.motion is not None and self.motion.running

    def kind_of(self, name: str) -> str:
        """Component kind of ``name`` ("" if unknown)."""
        if name == RAIL_ANCHOR:
            return "rail_anchor"
        if name == TABLE_HANDLE:
            return "table_handle"
        if name in self.hexapods:
            return "hexapod"
        if name in self.tool_kind:
            return "tool"
        if name in {t.name for t in self.cfg.trolleys}:
            return "trolley"
        return ""

    def brakes_engaged(self, name: str) -> bool | None:
        """Whether the brakes (plungers) of passive part ``name`` are engaged; None when
        ``name`` is not a passive part (rail anchor, table handle, hexapod)."""
        if name == RAIL_ANCHOR:
            return self.rail_brakes
        if name == TABLE_HANDLE:
            return self.table_plungers
        h = self.hexapods.get(name)
        return None if h is None else h.brakes

    def attachment_of(self, name: str) -> Attachment:
        """Component ``name`` as the interlocks see it latched (:mod:`engine.interlocks`)."""
        if not name:
            return Attachment()
        if name == RAIL_ANCHOR:
            return Attachment.passive(rail_part(self.rail_brakes))
        if name == TABLE_HANDLE:
            return Attachment.passive(table_part(self.table_plungers))
        if name in self.hexapods:
            return Attachment.passive(hexapod_part(name, self.hexapods[name].brakes))
        if self.kind_of(name) == "tool":
            return Attachment.tool(name)
        return Attachment.fixed(name)

    def attachment(self) -> Attachment:
        """What the tool changer holds now (per action; see :meth:`part_fixed`)."""
        return self.attachment_of(self.attached if self.locked else "")

    def part_fixed(self, name: str) -> bool:
        """True when part ``name`` cannot move: braked, plunged, or a trolley.

        The same answer as ``attachment_of(name).holds_still``, without building the record:
        the drag check after every dynamic step reads it.
        """
        engaged = self.brakes_engaged(name)
        return engaged if engaged is not None else self.kind_of(name) == "trolley"

    @property
    def dynamic(self) -> bool:
        """True when a latched passive part is free (full dynamics, module docstring); read
        every physics step, so without building an :class:`Attachment`."""
        return self.locked and self.brakes_engaged(self.attached) is False

    @property
    def stepping_dynamic(self) -> bool:
        """True when time advances by physics steps: :attr:`dynamic`, or always with
        ``physics.kinematic_free_space: false`` (for comparison and validation)."""
        return self.dynamic or not self.cfg.physics.kinematic_free_space

    # ========================================== what the interlocks read
    def arm_state(self) -> ArmState:
        """The arm's port state (velocities and torques as :meth:`arm_tau` explains)."""
        q, qd = self.robot.joint_states()
        if not self.stepping_dynamic:
            qd = self.qd_kin.copy()
        return ArmState(q=q, qd=qd, tau=self.arm_tau(), tool_pose=self.robot.tool_pose(),
                        gravity_compensation=self.gravity_comp, moving=self.moving,
                        protective_stop=self.pstop)

    def changer_state(self) -> ToolChangerState:
        """The tool changer's port state."""
        return ToolChangerState(locked=self.locked, air=self.air, attached=self.attached)

    def table_state(self) -> TableState:
        """The table's port state (the index within ``table.index_tolerance``)."""
        angle = self.table_angle()
        return TableState(angle, index_at(angle, self.indices, self.index_tol),
                          self.table_plungers)

    # ============================================================== geometry
    def carriage_position(self) -> float:
        """Carriage position along the rail [m]."""
        raw = p.getJointState(self.robot.body_id, self.scene.carriage_joint,
                              physicsClientId=self.cid)
        return float(JointState.of(raw).position)

    def table_angle(self) -> float:
        """Table angle [rad]."""
        raw = p.getJointState(self.scene.table, self.scene.table_joint, physicsClientId=self.cid)
        return float(JointState.of(raw).position)

    def set_rail(self, position: float) -> None:
        """Teleport the carriage (kinematic)."""
        p.resetJointState(self.robot.body_id, self.scene.carriage_joint, float(position), 0.0,
                          physicsClientId=self.cid)

    def set_table(self, angle: float) -> None:
        """Teleport the table top (kinematic)."""
        p.resetJointState(self.scene.table, self.scene.table_joint, float(angle), 0.0,
                          physicsClientId=self.cid)

    def reset_arm(self, q: FloatArray, qd: FloatArray | None = None) -> None:
        """Teleport the arm joints (kinematic playback; one PyBullet call)."""
        self.world.reset_joints(self.robot.body_id, self.arm_joints, q, qd)

    def base2world(self) -> FloatArray:
        """(4, 4) world pose of the robot base ``panda_link0`` (on the carriage)."""
        return self.world.link_transform(self.robot.body_id, self._base_link)

    def tool2world(self) -> FloatArray:
        """(4, 4) world pose of the tool frame (tool-changer mating face)."""
        return self.world.link_transform(self.robot.body_id, self._tool_link)

    def handle2world(self) -> FloatArray:
        """(4, 4) world pose of the table handle coupling."""
        return self.world.link_frame2world(self.scene.table, self.scene.table_handle_link)

    def plate2world(self, name: str) -> FloatArray:
        """(4, 4) world pose of hexapod ``name``'s top plate."""
        return self.world.base_transform(self.hexapods[name].bodies.plate)

    def top2base(self, name: str) -> FloatArray:
        """(4, 4) top-plate pose in the hexapod's base frame."""
        hb = self.hexapods[name].bodies
        return hb.world2base @ self.plate2world(name)

    def hexapod_coupling(self, name: str) -> FloatArray:
        """(4, 4) world pose of hexapod ``name``'s top-plate coupling."""
        return self.plate2world(name) @ self.hexapods[name].bodies.coupling2plate

    def tool_coupling(self, name: str) -> FloatArray:
        """(4, 4) world pose of a tool's coupling (its body frame)."""
        return self.world.base_transform(self.scene.tools[name])

    def trolley_coupling(self, name: str) -> FloatArray:
        """(4, 4) world pose of a trolley's calibration coupling (top corner, facing up)."""
        tr = next(t for t in self.cfg.trolleys if t.name == name)
        return transform_from_euler(tr.pose) @ translation([0.22, 0.15, 0.82]) @ \
            transform_from_euler([0, 0, 0, np.pi, 0, 0])

    def coupling(self, name: str) -> FloatArray:
        """(4, 4) current world pose of the coupling of component ``name``."""
        kind = self.kind_of(name)
        if kind == "rail_anchor":
            return self.anchor2world
        if kind == "table_handle":
            return self.handle2world()
        if kind == "hexapod":
            return self.hexapod_coupling(name)
        if kind == "tool":
            return self.tool_coupling(name)
        return self.trolley_coupling(name)

    def couplable(self) -> list[str]:
        """Names the tool changer can latch onto now (tools only when docked)."""
        tools = [t for t in self.tool_kind if t != self.tool_on_flange]
        return [RAIL_ANCHOR, TABLE_HANDLE, *self.hexapods, *tools,
                *(t.name for t in self.cfg.trolleys)]

    def aligned_part(self) -> tuple[str, float, float]:
        """Closest couplable component and its (distance, angle) from the tool frame."""
        tool = self.tool2world()
        best = ("", float("inf"), float("inf"))
        for name in self.couplable():
            d, a = alignment_error(tool, self.coupling(name))
            if d < best[1]:
                best = (name, d, a)
        return best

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

    # ============================================================ attachments
    def follow_attachments(self) -> None:
        """Move the mounted tool and the held part with the tool frame (kinematic)."""
        if self.tool_on_flange:
            pose = self.robot.tool_pose()  # the one PyBullet -> 7-vector conversion
            self.world.set_base_pose(self.scene.tools[self.tool_on_flange], pose)
            held = self.gripper_holding
            if held:
                self.world.set_base_pose(self.scene.parts[held], pose)

    def place_housings(self) -> None:
        """Current workpiece's housing on the hexapods, the other on its trolley."""
        visuals.place_housings(self)

    def update_legs(self) -> None:
        """Place the telescoping leg visuals from the plate poses (before rendering)."""
        visuals.update_legs(self)

    # ================================================================ brakes
    def _brake_hexapod(self, h: HexapodModel) -> None:
        if h.brake_constraint is None:
            plate = h.bodies.plate
            h.brake_constraint = self.world.fix((plate, -1), None,
                                                self.plate2world(h.bodies.name), 1e6)
        h.brakes = True

    def configure_motors(self) -> None:
        """Set the motors from the brake states (before dynamic steps).

        Engaged brakes/plungers hold their joint at the held position (a position motor capped
        at the holding force, so a stronger push slips and is caught as a drag); released ones
        leave only friction (a velocity motor with target 0 capped at the friction force).
        """
        rail = self.cfg.section("rail")
        table = self.cfg.section("table")
        cid = self.cid
        body, joint = self.robot.body_id, self.scene.carriage_joint
        if self.rail_brakes:
            p.setJointMotorControl2(body, joint, p.POSITION_CONTROL, targetPosition=self.rail_hold,
                                    targetVelocity=0.0, force=float(rail["brake_force"]),
                                    positionGain=POSITION_GAIN, physicsClientId=cid)
        else:
            p.setJointMotorControl2(body, joint, p.VELOCITY_CONTROL, targetVelocity=0.0,
                                    force=float(rail["friction"]), physicsClientId=cid)
        tb, tj = self.scene.table, self.scene.table_joint
        if self.table_plungers:
            p.setJointMotorControl2(tb, tj, p.POSITION_CONTROL, targetPosition=self.table_hold,
                                    targetVelocity=0.0, force=float(table["plunger_torque"]),
                                    positionGain=POSITION_GAIN, physicsClientId=cid)
        else:
            p.setJointMotorControl2(tb, tj, p.VELOCITY_CONTROL, targetVelocity=0.0,
                                    force=float(table["friction"]), physicsClientId=cid)
        q, _ = self.robot.joint_states()
        self.arm_targets(q, np.zeros(7))

    def arm_targets(self, q: FloatArray, qd: FloatArray) -> None:
        """Joint position + velocity targets of the arm motors (torques capped)."""
        p.setJointMotorControlArray(self.robot.body_id, self.arm_joints,
                                    p.POSITION_CONTROL, targetPositions=q.tolist(),
                                    targetVelocities=qd.tolist(), forces=self._forces,
                                    positionGains=self._kp, velocityGains=self._kd,
                                    physicsClientId=self.cid)

    def engage_latched_brakes(self) -> None:
        """Safe state after a stop: engage what can be engaged on the latched part."""
        if self.rail_brakes is False:
            self.rail_brakes = True
            self.rail_hold = self.carriage_position()
        if self.table_plungers is False:
            angle = self.table_angle()
            if self.nearest_index(angle)[1] <= self.index_tol:
                self.table_plungers = True
                self.table_hold = angle
        for h in self.hexapods.values():
            if not h.brakes:
                self._brake_hexapod(h)
        self.configure_motors()

    def nearest_index(self, angle: float) -> tuple[int, float]:
        """Index nearest to ``angle`` and its angular distance (rad)."""
        return nearest_index(angle, self.indices)

    # ============================================================ stopping
    def protective_stop(self, reason: str, device: str = ARM, **data: Any) -> None:
        """Stop the arm (motion FAILS), hold, engage the brakes; record why."""
        self.pstop = reason
        m = self.motion
        if m is not None and m.running:
            m.fail(ProtectiveStop(reason, device=device))
        self.qd_kin = np.zeros(7)
        self.engage_latched_brakes()
        self.emit(device, "protective_stop", reason, "error", **data)

    def hold(self) -> None:
        """Hold the current configuration (after stop/cancel)."""
        self.qd_kin = np.zeros(7)
        if self.stepping_dynamic:
            q, _ = self.robot.joint_states()
            self.arm_targets(q, np.zeros(7))

    # ============================================================ advancing
    def advance(self, dt: float) -> None:
        """Let ``dt`` seconds of cell time pass (see :mod:`sim.cell.stepping`)."""
        stepping.advance(self, dt)

    # ============================================================ readouts
    def arm_tau(self) -> FloatArray:
        """Joint torques (7,) N m: measured (dynamic) or RNEA of the commanded motion."""
        if self.stepping_dynamic:
            return np.asarray(self.last_tau, dtype=np.float64)
        q, _ = self.robot.joint_states()
        return self.model.rnea(q, self.qd_kin, self.qdd_kin)

    def hexapod_margin(self, name: str) -> tuple[FloatArray, float]:
        """Leg lengths (6,) and smallest limit margin (see :func:`stepping.hexapod_margin`)."""
        return stepping.hexapod_margin(self, name)

    def rotate_handle_path(self, angles: FloatArray) -> FloatArray:
        """(K, 4, 4) world poses of the handle coupling at table angles ``angles`` (rad)."""
        centre = self.scene.table_centre2world
        return np.array([centre @ rot_z(float(a)) @ self.handle2top for a in angles])
