"""Tool changer, gripper and screwdriver of the fake cell."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ..errors import DeviceError
from ..interlocks import (
    CHANGER,
    Offset,
    check_fingertip_exchange,
    check_latch_change,
    check_tool_usable,
    check_unlock,
)
from ..ports import (
    GripperState,
    Motion,
    MotionStatus,
    ScrewdriverState,
    ScrewProgram,
    ScrewResult,
    ToolChangerState,
)
from .kinematics import null_space_offset, q_from_flange_in_base
from .motion import FakeMotion
from .poses import compose, invert, pose_error
from .world import COUPLABLE, FakeWorld, TimedJob

GRIPPER_SPEED = 0.1          # m/s finger opening speed
FINGERTIP_TIME = 2.0         # s to swap fingertips
SEAT_ANGLE = 3.0 * np.pi     # rad of free running before a screw head seats
SCREW_STIFFNESS = 0.5        # N m/rad after seating
SHORT_FRACTION = 0.4         # a short screw reaches only this fraction of the target torque


class FakeToolChanger:
    """Pneumatic tool changer: lock couples the aligned part and snaps the flange onto it."""

    def __init__(self, world: FakeWorld) -> None:
        self._w = world

    def state(self) -> ToolChangerState:
        """Latch, air and what is attached."""
        self._w.sync()
        return self._w.changer_state()

    def set_air(self, on: bool) -> None:
        """Switch the compressed air."""
        w = self._w
        w.sync()
        if w.air != bool(on):
            w.air = bool(on)
            w.emit(CHANGER, "air", f"Compressed air {'on' if on else 'off'}")

    def lock(self) -> None:
        """Close the latch, coupling the nearest aligned part (see the module docstring)."""
        w = self._w
        w.sync()
        with w.refusals():
            check_latch_change("lock", w.changer_state(), w.arm_state())
        if w.locked:
            return
        flange = w.flange()
        best, best_d = None, np.inf
        for c in w.components():
            if c.kind in COUPLABLE and w.aligned(flange, c.coupling):
                d = pose_error(flange, c.coupling)[0]
                if d < best_d:
                    best, best_d = c, d
        if w.take_fault("lock_fails", CHANGER):
            raise w.fault(CHANGER, "The tool-changer latch did not close (lock failed); "
                                   "check air pressure and alignment, then lock again")
        w.locked = True
        if best is None:
            w.emit(CHANGER, "locked", "Latch closed with nothing aligned (nothing attached)")
            return
        fib = best.coupling.copy()
        fib[:3] -= w.base_position()
        w.q = q_from_flange_in_base(fib) + null_space_offset(w.q)
        w.attached = best.name
        w.emit(CHANGER, "latched", f"Latched onto {best.name} ({best.kind})",
               offset_mm=round(best_d * 1e3, 3))

    def unlock(self) -> None:
        """Open the latch; refused for an undocked tool and a released passive part."""
        w = self._w
        w.sync()
        held = w.attachment()
        dock = None
        if held.kind == "tool":
            slot = w.tool_slot[held.name]
            dock = Offset(slot, *pose_error(w.flange(), w.slot_pose[slot]),
                          w.config.latch_tolerance)
        with w.refusals():
            check_unlock(w.changer_state(), w.arm_state(), held, dock)
        if not w.locked:
            return
        name = w.attached
        if held.kind == "tool":
            w.tool_pose[name] = w.slot_pose[w.tool_slot[name]].copy()
        w.locked = False
        w.attached = ""
        w.emit(CHANGER, "unlatched" if name else "unlocked",
               f"Unlatched from {name}" if name else "Latch opened")


class _MountedTool:
    def __init__(self, world: FakeWorld, kind: str) -> None:
        self._w = world
        self._kind = kind

    def _name(self) -> str:
        """The tool of this kind on the flange, else the first configured one (its device
        name)."""
        w = self._w
        if w.locked and w.tool_kind.get(w.attached) == self._kind:
            return w.attached
        return next((n for n, k in w.tool_kind.items() if k == self._kind), self._kind)

    def _check_mounted(self, action: str) -> None:
        w = self._w
        w.sync()
        with w.refusals():
            check_tool_usable(self._name(), action, w.changer_state(),
                              busy=self._kind in w.tool_jobs)

    def _job(self, duration: float, on_end: Callable[[FakeMotion], None],
             **data: Any) -> FakeMotion:
        w = self._w
        now = w.clock.now()
        motion = FakeMotion(w.sync, w.clock.now, now, duration, self._cancel)
        w.tool_jobs[self._kind] = TimedJob(motion, now + duration, lambda: on_end(motion), data)
        return motion

    def _cancel(self, motion: FakeMotion) -> None:
        job = self._w.tool_jobs.get(self._kind)
        if job is not None and job.motion is motion:
            del self._w.tool_jobs[self._kind]
            motion.finish(MotionStatus.STOPPED)


class FakeGripper(_MountedTool):
    """Parallel gripper: closes onto a part whose centre is within 1 cm of the flange."""

    def __init__(self, world: FakeWorld) -> None:
        super().__init__(world, "gripper")

    def _width(self) -> float:
        w = self._w
        job = w.tool_jobs.get("gripper")
        if job is None or "width_from" not in job.data:
            return w.width
        u = job.motion.progress
        return float(job.data["width_from"] + u * (job.data["width_to"] - job.data["width_from"]))

    def state(self) -> GripperState:
        """Opening, held part and fingertips."""
        self._w.sync()
        return GripperState(width=self._width(), holding=self._w.holding,
                            fingertips=self._w.fingertips)

    def open(self, width: float | None = None) -> Motion:
        """Open to ``width`` [m] (fully when None); releases a held part at once."""
        self._check_mounted("open")
        w = self._w
        target = w.config.gripper_max_width if width is None else float(width)
        if not 0.0 <= target <= w.config.gripper_max_width:
            raise DeviceError(f"Expected a gripper width in [0, {w.config.gripper_max_width}] m, "
                              f"got {width}", device="gripper")
        if w.holding:
            w.emit("gripper", "released", f"Released {w.holding}")
            w.holding = ""
        start = w.width

        def done(motion: FakeMotion) -> None:
            w.width = target
            motion.finish(MotionStatus.SUCCEEDED)

        return self._job(max(0.1, abs(target - start) / GRIPPER_SPEED), done,
                         width_from=start, width_to=target)

    def close(self, force: float = 20.0) -> Motion:
        """Close with ``force`` [N]; FAILED with a DeviceFault when the part slips."""
        self._check_mounted("close")
        w = self._w
        flange = w.flange()
        part = ""
        for name, pose in w.part_pose.items():
            if (np.linalg.norm(pose[:3] - flange[:3]) <= 0.01 and w.part_width[name] <= w.width
                    and name != w.holding):
                part = name
        target = w.part_width[part] if part else 0.0
        slips = w.take_fault("gripper_slips", "gripper")
        start = w.width

        def done(motion: FakeMotion) -> None:
            if slips:
                w.width = 0.0
                motion.finish(MotionStatus.FAILED, w.fault(
                    "gripper", f"{part or 'The part'} slipped out of the fingers while closing "
                               f"at {force} N; check the fingertips and the grasp pose"))
                return
            w.width = target
            if part:
                w.holding = part
                w.grasp = compose(invert(w.flange()), w.part_pose[part])
                w.emit("gripper", "grasped", f"Holding {part}")
            motion.finish(MotionStatus.SUCCEEDED)

        return self._job(max(0.1, abs(start - target) / GRIPPER_SPEED), done,
                         width_from=start, width_to=target)

    def exchange_fingertips(self, fingertips: str) -> Motion:
        """Swap fingertips; the gripper must be empty and at the fingertip station."""
        self._check_mounted("exchange fingertips")
        w = self._w
        if fingertips not in w.config.fingertip_sets:
            raise DeviceError(f"Unknown fingertip set {fingertips!r}; expected one of "
                              f"{list(w.config.fingertip_sets)}", device="gripper")
        station = Offset("fingertip_station",
                         *pose_error(w.flange(), np.array(w.config.fingertip_station)),
                         w.config.latch_tolerance)
        with w.refusals():
            check_fingertip_exchange(self._name(), self.state(), station)

        def done(motion: FakeMotion) -> None:
            w.fingertips = fingertips
            w.emit("gripper", "fingertips", f"Fingertips {fingertips} mounted")
            motion.finish(MotionStatus.SUCCEEDED)

        return self._job(FINGERTIP_TIME, done)


class FakeScrewdriver(_MountedTool):
    """Screwdriver: runs free for ``SEAT_ANGLE``, then torque grows by ``SCREW_STIFFNESS``."""

    def __init__(self, world: FakeWorld) -> None:
        super().__init__(world, "screwdriver")

    def _readings(self) -> tuple[float, float]:
        w = self._w
        job = w.tool_jobs.get("screwdriver")
        if job is None:
            return w.screw_torque, w.screw_angle
        angle = job.data["speed"] * (w.clock.now() - job.motion.start)
        return _torque(angle, job.data["cap"]), angle

    def state(self) -> ScrewdriverState:
        """Running flag, torque [N m] and angle [rad]."""
        self._w.sync()
        torque, angle = self._readings()
        return ScrewdriverState(running="screwdriver" in self._w.tool_jobs, torque=torque,
                                angle=angle, last_result=self._w.screw_result)

    def run(self, program: ScrewProgram) -> Motion:
        """Run ``program``; FAILED with a DeviceFault when the target is not reached."""
        self._check_mounted("run a program")
        w = self._w
        if program.mode not in ("torque", "angle") or min(program.target, program.limit,
                                                           program.speed) <= 0.0:
            raise DeviceError(f"Expected mode 'torque' or 'angle' and positive target, limit "
                              f"and speed, got {program}", device="screwdriver")
        short = w.take_fault("screw_short", "screwdriver")
        cap = SHORT_FRACTION * (program.target if program.mode == "torque" else program.limit)
        cap = cap if short else np.inf
        if program.mode == "torque":
            reach = SEAT_ANGLE + program.target / SCREW_STIFFNESS
            end_angle = min(reach, program.limit) if not short else program.limit
            ok = not short and reach <= program.limit
        else:
            over = SEAT_ANGLE + program.limit / SCREW_STIFFNESS
            end_angle = min(program.target, over)
            ok = not short and program.target < over
        end_angle = float(end_angle)

        def done(motion: FakeMotion) -> None:
            torque = _torque(end_angle, cap)
            w.screw_torque, w.screw_angle = torque, end_angle
            reason = "" if ok else ("torque did not build up (stripped or missing screw)" if short
                                    else f"{program.mode} target {program.target} not reached "
                                         f"within the limit {program.limit}")
            w.screw_result = ScrewResult(ok, torque, end_angle, reason)
            if ok:
                w.emit("screwdriver", "screw_done", f"Screw done: {torque:.2f} N m, "
                                                    f"{end_angle:.2f} rad")
                motion.finish(MotionStatus.SUCCEEDED)
            else:
                motion.finish(MotionStatus.FAILED, w.fault(
                    "screwdriver", f"Screw failed: {reason} (torque {torque:.2f} N m at "
                                   f"{end_angle:.2f} rad)"))

        return self._job(end_angle / program.speed, done, speed=program.speed, cap=cap)


def _torque(angle: float, cap: float) -> float:
    return float(min(cap, SCREW_STIFFNESS * max(0.0, angle - SEAT_ANGLE)))
