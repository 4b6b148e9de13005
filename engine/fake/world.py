"""State of the fake cell and how it evolves with time (internal to :mod:`engine.fake`).

Design: **lazy time**. Nothing runs in the background. Every public call of a fake device and
every read of a :class:`~engine.fake.motion.FakeMotion` first calls :meth:`FakeWorld.sync`,
which brings the world from the last synchronised time to ``clock.now()``: the arm moves along
its trajectory in steps of at most ``config.step`` seconds, every step is resolved against the
passive part the flange is latched to (rail carriage, table, hexapod top plate), and limits are
checked at every step. So the fake works with :class:`~engine.clock.ManualClock` (tests, fully
deterministic) and with :class:`~engine.clock.WallClock` alike.
"""

from __future__ import annotations

from collections.abc import Callable
from contextlib import AbstractContextManager
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import DeviceError, DeviceFault, ProtectiveStop
from ..events import DeviceEvent, Level
from ..interlocks import (
    ARM,
    RAIL,
    RAIL_ANCHOR,
    TABLE,
    TABLE_HANDLE,
    Attachment,
    RefusalTally,
    hexapod_part,
    index_at,
    rail_part,
    recorded_refusals,
    table_part,
)
from ..ports import ArmState, Clock, Component, ComponentKind, MotionStatus, ToolChangerState
from .config import FakeCellConfig, FakeHexapodConfig
from .kinematics import Q_HOME, flange_in_base_from_q
from .motion import FakeMotion
from .poses import axis_rotation, compose, invert, pose_error, qmul, rotate

FloatArray = NDArray[np.float64]
#: Component kinds the tool changer can couple to (rack slots and the fingertip station are
#: places, not parts).
COUPLABLE: frozenset[str] = frozenset({"tool", "rail_anchor", "table_handle", "hexapod",
                                       "fixture", "trolley"})


def _arr(values: Any) -> FloatArray:
    return np.array(values, dtype=np.float64)


@dataclass
class HexapodModel:
    """Geometry and state of one fake hexapod (leg i joins ``base_anchors[i]`` and
    ``top_anchors[i]``)."""

    name: str
    base: FloatArray
    top: FloatArray
    top2coupling: FloatArray
    base_anchors: FloatArray          # (6, 3) world
    top_anchors: FloatArray           # (6, 3) top-plate frame
    leg_min: float = 0.0
    leg_max: float = 0.0
    brakes: bool = True

    @classmethod
    def from_config(cls, c: FakeHexapodConfig) -> HexapodModel:
        base_deg = np.array([-15.0, 15.0, 105.0, 135.0, 225.0, 255.0])
        top_deg = base_deg + np.array([-30.0, 30.0, -30.0, 30.0, -30.0, 30.0])
        base_pose = _arr(c.base_pose)

        def circle(r: float, deg: FloatArray) -> FloatArray:
            a = np.radians(deg)
            return np.stack([r * np.cos(a), r * np.sin(a), np.zeros(6)], axis=1)

        anchors = np.array([base_pose[:3] + rotate(base_pose[3:], p)
                            for p in circle(c.base_radius, base_deg)])
        model = cls(c.name, base_pose, _arr(c.top_pose), _arr(c.top2coupling), anchors,
                    circle(c.top_radius, top_deg))
        legs = model.leg_lengths(model.top)
        model.leg_min = c.leg_min if c.leg_min > 0.0 else float(legs.min()) - c.stroke
        model.leg_max = c.leg_max if c.leg_max > 0.0 else float(legs.max()) + c.stroke
        return model

    def leg_lengths(self, top: FloatArray) -> FloatArray:
        """Leg lengths (6,) [m] for a top-plate pose (7,)."""
        ends = np.array([top[:3] + rotate(top[3:], p) for p in self.top_anchors])
        return np.asarray(np.linalg.norm(ends - self.base_anchors, axis=1), dtype=np.float64)

    def margin(self, top: FloatArray) -> float:
        """Smallest slack [m] to the leg limits (>= 0 inside)."""
        legs = self.leg_lengths(top)
        return float(min((legs - self.leg_min).min(), (self.leg_max - legs).min()))

    def coupling(self) -> FloatArray:
        return compose(self.top, self.top2coupling)


@dataclass
class ArmJob:
    """A running arm trajectory: joint samples ``qs`` (K, 7) at absolute times ``times``."""

    motion: FakeMotion
    times: FloatArray
    qs: FloatArray
    collision_at: float | None = None


@dataclass
class TimedJob:
    """A gripper or screwdriver action: ``on_end(world)`` runs when ``end`` is reached."""

    motion: FakeMotion
    end: float
    on_end: Callable[[], None]
    data: dict[str, Any] = field(default_factory=dict)


class FakeWorld:
    """Everything the fake cell knows; devices are thin views on it."""

    def __init__(self, config: FakeCellConfig, clock: Clock) -> None:
        self.config = config
        self.clock = clock
        self.t_sync = clock.now()
        self.events: list[DeviceEvent] = []
        self.nudge_refusals = RefusalTally()   # refused guiding nudges (fake/guiding.py)
        self.faults: list[list[Any]] = []          # [kind, device, remaining]
        self.stuck: set[str] = set()               # devices whose brakes failed to engage
        self.q = Q_HOME.copy()
        self.qd = np.zeros(7)
        self.gravity_compensation = False
        self.protective_stop = ""
        self.arm_job: ArmJob | None = None
        self.rail_origin = _arr(config.rail_origin)
        self.rail_axis = _arr(config.rail_axis) / np.linalg.norm(config.rail_axis)
        self.rail_position = float(config.rail_position)
        self.rail_brakes = True
        self.rail_anchor = _arr(config.rail_anchor)
        self.table_centre = _arr(config.table_centre)
        self.table_axis = _arr(config.table_axis) / np.linalg.norm(config.table_axis)
        self.table_angle = float(config.table_angle)
        self.plungers = True
        #: The part's state at its last "guided" event, by device (:mod:`engine.fake.guiding`).
        self.guided_at: dict[str, FloatArray] = {}
        self.hexapods = {h.name: HexapodModel.from_config(h) for h in config.hexapods}
        self.locked = False
        self.air = True
        self.attached = ""
        self.tool_kind = {t.name: t.kind for t in config.tools}
        self.tool_slot = {t.name: t.slot for t in config.tools}
        self.slot_pose = {t.slot: _arr(t.slot_pose) for t in config.tools}
        self.tool_pose = {t.name: _arr(t.slot_pose) for t in config.tools}
        self.fixed = {f.name: (f.kind, _arr(f.pose)) for f in config.fixed}
        self.part_pose = {p.name: _arr(p.pose) for p in config.parts}
        self.part_width = {p.name: p.width for p in config.parts}
        self.width = config.gripper_max_width
        self.holding = ""
        self.grasp = np.zeros(7)                   # part pose in the flange frame
        self.fingertips = config.fingertips
        self.tool_jobs: dict[str, TimedJob] = {}
        self.screw_torque = 0.0
        self.screw_angle = 0.0
        self.screw_result: Any = None

    # --- geometry ----------------------------------------------------------------------------

    def base_position(self) -> FloatArray:
        return self.rail_origin + self.rail_position * self.rail_axis

    def flange(self, q: FloatArray | None = None) -> FloatArray:
        """World flange pose (the base has the world's orientation and rides on the rail)."""
        fib = flange_in_base_from_q(self.q if q is None else q)
        return np.concatenate([fib[:3] + self.base_position(), fib[3:]])

    def handle_pose(self, angle: float) -> FloatArray:
        rot = axis_rotation(self.table_axis, angle)
        h = _arr(self.config.table_handle)
        pos = self.table_centre + rotate(rot, h[:3] - self.table_centre)
        return np.concatenate([pos, qmul(rot, h[3:])])

    def table_index(self) -> int | None:
        return index_at(self.table_angle, self.config.index_angles, self.config.index_tolerance)

    def components(self) -> list[Component]:
        cfg = self.config
        out = [Component(RAIL_ANCHOR, "rail_anchor", self.rail_anchor.copy()),
               Component(TABLE_HANDLE, "table_handle", self.handle_pose(self.table_angle))]
        out += [Component(h.name, "hexapod", h.coupling()) for h in self.hexapods.values()]
        out += [Component(n, "tool", p.copy()) for n, p in self.tool_pose.items()]
        out += [Component(s, "rack_slot", p.copy()) for s, p in self.slot_pose.items()]
        out.append(Component("fingertip_station", "fingertip_station",
                             _arr(cfg.fingertip_station)))
        kinds: dict[str, ComponentKind] = {"fixture": "fixture", "trolley": "trolley"}
        out += [Component(n, kinds[k], p.copy()) for n, (k, p) in self.fixed.items()]
        return out

    def kind_of(self, name: str) -> str:
        """The kind of component ``name`` ("" when there is none), in the order of
        :meth:`components`, without computing their poses (read several times per nudge)."""
        if name == RAIL_ANCHOR:
            return "rail_anchor"
        if name == TABLE_HANDLE:
            return "table_handle"
        if name in self.hexapods:
            return "hexapod"
        if name in self.tool_pose:
            return "tool"
        if name in self.slot_pose:
            return "rack_slot"
        if name == "fingertip_station":
            return "fingertip_station"
        return self.fixed[name][0] if name in self.fixed else ""

    def aligned(self, pose: FloatArray, target: FloatArray) -> bool:
        d, a = pose_error(pose, target)
        return d <= self.config.latch_tolerance[0] and a <= self.config.latch_tolerance[1]

    # --- what the interlocks read (engine.interlocks) ---------------------------------------

    def arm_state(self) -> ArmState:
        """The arm's port state (torques are not modelled: zeros)."""
        return ArmState(q=self.q.copy(), qd=self.qd.copy(), tau=np.zeros(7),
                        tool_pose=self.flange(), gravity_compensation=self.gravity_compensation,
                        moving=self.arm_job is not None, protective_stop=self.protective_stop)

    def changer_state(self) -> ToolChangerState:
        """The tool changer's port state."""
        return ToolChangerState(locked=self.locked, air=self.air, attached=self.attached)

    def attachment(self) -> Attachment:
        """What the latch holds, with the brakes of a passive part."""
        name = self.attached if self.locked else ""
        if not name:
            return Attachment()
        kind = self.kind_of(name)
        if kind == "tool":
            return Attachment.tool(name)
        if kind == "rail_anchor":
            return Attachment.passive(rail_part(self.rail_brakes))
        if kind == "table_handle":
            return Attachment.passive(table_part(self.plungers))
        if kind == "hexapod":
            return Attachment.passive(hexapod_part(name, self.hexapods[name].brakes))
        return Attachment.fixed(name)

    # --- events, refusals, faults ------------------------------------------------------------

    def emit(self, device: str, kind: str, message: str, level: Level = "info",
             **data: Any) -> None:
        self.events.append(DeviceEvent(self.clock.now(), device, kind, message, level, data))

    def refusals(self) -> AbstractContextManager[None]:
        """Record an interlock refusal raised inside the block as a device event, re-raise."""
        return recorded_refusals(self.emit)

    def take_fault(self, kind: str, device: str) -> bool:
        for f in self.faults:
            if f[0] == kind and f[1] in ("", device) and f[2] > 0:
                f[2] -= 1
                if f[2] == 0:
                    self.faults.remove(f)
                return True
        return False

    def fault(self, device: str, message: str) -> DeviceFault:
        self.emit(device, "fault", message, "error")
        return DeviceFault(message, device=device)

    # --- time --------------------------------------------------------------------------------

    def sync(self) -> None:
        """Advance the world to ``clock.now()`` (see the module docstring)."""
        now = self.clock.now()
        if now <= self.t_sync:
            return
        t = self.t_sync
        self.t_sync = now                 # re-entrant calls from callbacks are no-ops
        job = self.arm_job
        if job is not None:
            while t < now and self.arm_job is job:
                t_next = min(now, t + self.config.step)
                self._arm_step(job, t_next, t_next - t)
                t = t_next
        for name, tj in list(self.tool_jobs.items()):
            if now >= tj.end:
                del self.tool_jobs[name]
                tj.on_end()

    def _arm_step(self, job: ArmJob, t: float, dt: float) -> None:
        if job.collision_at is not None and t >= job.collision_at:
            self.stop_arm(job, MotionStatus.FAILED, self.fault(
                ARM, "Collision detected: the arm stopped and holds position; remove the "
                     "obstacle, then reset the protective stop"), stop_reason="collision")
            return
        q_new = np.array([np.interp(t, job.times, job.qs[:, j]) for j in range(7)])
        q_old = self.q.copy()
        reason = self.apply_q(q_new)
        if reason:
            self.stop_arm(job, MotionStatus.FAILED,
                          ProtectiveStop(f"Protective stop: {reason}", device=ARM),
                          stop_reason=reason)
            return
        self.qd = (self.q - q_old) / max(dt, 1e-9)
        if t >= job.times[-1]:
            self.stop_arm(job, MotionStatus.SUCCEEDED)

    def stop_arm(self, job: ArmJob, status: MotionStatus, error: DeviceError | None = None,
                 stop_reason: str = "") -> None:
        """End the arm job; a failure is a protective stop that makes the cell safe."""
        self.arm_job = None
        self.qd = np.zeros(7)
        job.motion.finish(status, error)
        if stop_reason:
            self.protective_stop = stop_reason
            self.emit(ARM, "protective_stop", f"Protective stop: {stop_reason}", "error")
            self.make_safe()
        elif status is MotionStatus.SUCCEEDED:
            self.emit(ARM, "motion_done", "Arm motion finished")

    # --- constraints -------------------------------------------------------------------------

    def apply_q(self, q_new: FloatArray) -> str:
        """Move the arm to ``q_new`` and carry what the flange holds; returns why that is
        impossible ("" when fine; nothing changes then)."""
        cfg = self.config
        tol_d, tol_a = cfg.drag_tolerance
        held = self.attachment()
        kind = self.kind_of(held.name) if held.name else ""
        if held.holds_still:
            return f"the motion would drag {held.name}, which is braked or fixed"
        if kind == "rail_anchor":
            fib = flange_in_base_from_q(q_new)
            base_new = self.rail_anchor[:3] - fib[:3]
            delta = base_new - self.rail_origin
            s = float(delta @ self.rail_axis)
            off = float(np.linalg.norm(delta - s * self.rail_axis))
            _, ang = pose_error(fib, self.rail_anchor)
            if off > tol_d or ang > tol_a:
                return (f"torque limit: the push leaves the rail axis by {off * 1e3:.1f} mm and "
                        f"{np.degrees(ang):.1f} deg (limits {tol_d * 1e3:.1f} mm, "
                        f"{np.degrees(tol_a):.1f} deg)")
            lo, hi = cfg.rail_range
            if not lo <= s <= hi:
                return f"rail end stop: carriage at {s:.3f} m is outside [{lo}, {hi}] m"
            self.rail_position = s
        elif kind == "table_handle":
            flange = self.flange(q_new)
            angle = self._table_angle_for(flange[:3])
            d, a = pose_error(flange, self.handle_pose(angle))
            if d > tol_d or a > tol_a:
                return (f"torque limit: the handle is pushed {d * 1e3:.1f} mm / "
                        f"{np.degrees(a):.1f} deg off the table's circle")
            self.table_angle = angle
        elif kind == "hexapod":
            h = self.hexapods[self.attached]
            top = compose(self.flange(q_new), invert(h.top2coupling))
            margin = h.margin(top)
            if margin < 0.0:
                return (f"{h.name} leg limit: a leg would be {-margin * 1e3:.1f} mm outside "
                        f"[{h.leg_min:.3f}, {h.leg_max:.3f}] m")
            h.top = top
        self.q = q_new.copy()
        flange = self.flange()
        if kind == "tool":
            self.tool_pose[self.attached] = flange
        if self.holding:
            self.part_pose[self.holding] = compose(flange, self.grasp)
        return ""

    def _table_angle_for(self, p: FloatArray) -> float:
        """Table angle that puts the handle nearest ``p``, continuous from the current one."""
        def planar(v: FloatArray) -> FloatArray:
            r = v - self.table_centre
            return r - (r @ self.table_axis) * self.table_axis

        a_now = planar(self.handle_pose(self.table_angle)[:3])
        a_new = planar(p)
        cross = float(np.cross(a_now, a_new) @ self.table_axis)
        return self.table_angle + float(np.arctan2(cross, float(a_now @ a_new)))

    # --- safety ------------------------------------------------------------------------------

    def make_safe(self) -> None:
        """Engage every brake and plunger that can be engaged; cancel the screwdriver."""
        if not self.rail_brakes and RAIL not in self.stuck:
            self.rail_brakes = True
            self.emit(RAIL, "brakes_engaged", "Rail brakes engaged (safe state)")
        if not self.plungers and TABLE not in self.stuck and self.table_index() is not None:
            self.plungers = True
            self.emit(TABLE, "plungers_engaged", "Table plungers engaged (safe state)")
        for h in self.hexapods.values():
            if not h.brakes and h.name not in self.stuck:
                h.brakes = True
                self.emit(h.name, "brakes_engaged", f"{h.name} brakes engaged (safe state)")
        job = self.tool_jobs.pop("screwdriver", None)
        if job is not None:
            job.motion.finish(MotionStatus.STOPPED)
