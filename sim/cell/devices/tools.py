"""Gripper with exchangeable fingertips and the screwdriver (thesis 2.1.3), both usable only
while mounted on the tool changer.

Gripper: ``close`` grasps the part whose grasp pose is within 5 mm / 0.05 rad of the tool frame
(0.3 s); the part then follows the tool. ``exchange_fingertips`` needs the tool frame at the
fingertip station (1 s). Screwdriver model (assumed): the spindle turns at ``speed``; the head
seats after ``seat_angle`` = 4 pi rad (two turns), then the torque rises linearly with
``screwdriver.stiffness`` [N m/rad]. Torque mode succeeds when the target torque is reached
before the angle limit; angle mode when the target angle is reached below the torque limit.
``screw_short`` makes the joint stall at 60 % of the target torque.

Run variation (:mod:`sim.cell.variation`, set by :meth:`sim.cell.SimCell.reseed`): each close
of the gripper draws where the part sits in the fingers (``grasp_``: offset and slip); each
fastening draws the torque scatter (the joint turns on until the actual torque, ``factor``
times the target, is reached; the extra turn pulls the head in by ``pitch`` per turn:
``depth_``) and the head's seating height (``seating_``). The measuring station reads them.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from engine.errors import DeviceError, DeviceFault
from engine.interlocks import Offset, check_fingertip_exchange, check_tool_usable
from engine.ports import GripperState, Motion, ScrewdriverState, ScrewProgram, ScrewResult
from sim.conventions import transform_from_pose7

from ..core import CellCore
from ..motion import TimedMotion
from ..poses import alignment_error, transform_from_euler, translation
from ..variation import RunVariation

GRASP_TOLERANCE = (0.005, 0.05)
STATION_TOLERANCE = (0.005, 0.05)
MAX_WIDTH = 0.08
SEAT_ANGLE = 4.0 * np.pi

FloatArray = NDArray[np.float64]


def _check_usable(core: CellCore, name: str, action: str) -> None:
    """The tool acts only while mounted and idle (:func:`engine.interlocks.check_tool_usable`)."""
    busy = any(m.device == name and m.running for m in core.timed)
    with core.refusals():
        check_tool_usable(name, action, core.latch.state(), busy)


class SimGripper:
    """See :class:`engine.ports.Gripper`; what it holds is the rack's
    (:attr:`sim.cell.parts.ToolRack.holding`)."""

    def __init__(self, core: CellCore) -> None:
        self._c = core
        self._rack = core.rack
        self.name = next(t.name for t in core.rack.tools.values() if t.tool_kind == "gripper")
        self.width = MAX_WIDTH
        tool = next(t for t in core.cfg.tools if t.name == self.name)
        self.fingertips = tool.fingertips or "standard"
        #: The run's deviations (None: the nominal cell).
        self.variation: RunVariation | None = None
        #: The last grasp: the part in the tool frame (4, 4) and its slip [m].
        self.grasp_: tuple[FloatArray, float] = (np.eye(4), 0.0)
        #: Width [m] of every part on the trolleys, by name.
        self._widths = {pt.name: pt.width for tr in core.cfg.trolleys for pt in tr.parts}

    def state(self) -> GripperState:
        """Opening, held part and fingertips."""
        return GripperState(self.width, self._rack.holding, self.fingertips)

    def open(self, width: float | None = None) -> Motion:
        """Open to ``width`` [m] (fully when None); releases a held part where it is."""
        c = self._c
        _check_usable(c, self.name, "open")
        w = MAX_WIDTH if width is None else float(width)
        if not 0.0 <= w <= MAX_WIDTH:
            raise DeviceError(f"{self.name}: expected a width in [0, {MAX_WIDTH}] m, got {w}",
                              device=self.name)
        rack = self._rack
        held = rack.holding

        def finish() -> DeviceError | None:
            self.width = w
            if held:
                rack.holding = ""
                c.emit(self.name, "released", f"{self.name}: released {held}", part=held)
            return None

        return self._start(0.3, finish)

    def close(self, force: float = 20.0) -> Motion:
        """Close with ``force`` [N]; grasps the aligned part (module docstring)."""
        c = self._c
        _check_usable(c, self.name, "close")
        if not 0.0 < float(force) <= 140.0:
            raise DeviceError(f"{self.name}: expected a force in (0, 140] N, got {force}",
                              device=self.name)
        rack = self._rack
        tool = c.tool2world()
        part = ""
        for name in self._widths:
            d, a = alignment_error(tool, self._part_pose(name))
            if d <= GRASP_TOLERANCE[0] and a <= GRASP_TOLERANCE[1] and name != rack.holding:
                part = name
        slips = c.faults.take("gripper_slips", self.name)
        if self.variation is not None:
            offset, slip = self.variation.grasp_offset()
            self.grasp_ = (translation(offset), slip)

        def finish() -> DeviceError | None:
            if slips:
                self.width = 0.0
                rack.holding = ""
                c.emit(self.name, "fault", f"{self.name}: the part slipped out of the fingers "
                                           f"(injected gripper_slips)", "error",
                       fault="gripper_slips")
                return DeviceFault(f"{self.name}: the part slipped; nothing is held: re-grasp",
                                   device=self.name)
            if part:
                self.width = self._widths[part]
                rack.holding = part
                c.emit(self.name, "grasped", f"{self.name}: holding {part}", part=part)
            else:
                self.width = 0.0
            return None

        return self._start(0.3, finish)

    def _part_pose(self, name: str) -> FloatArray:
        """Current grasp pose of part ``name`` (its body frame; its configured grasp until
        moved)."""
        return transform_from_pose7(self._c.world.base_pose(self._rack.loose_parts[name]))

    def exchange_fingertips(self, fingertips: str) -> Motion:
        """Swap the fingertip set at the fingertip station."""
        c = self._c
        _check_usable(c, self.name, "exchange fingertips")
        sets = list(c.cfg.section("fingertip_station")["sets"])
        if fingertips not in sets:
            raise DeviceError(f"{self.name}: expected fingertips in {sets}, got {fingertips!r}",
                              device=self.name)
        station = transform_from_euler(c.cfg.section("fingertip_station")["pose"])
        offset = Offset("fingertip_station", *alignment_error(c.tool2world(), station),
                        STATION_TOLERANCE)
        with c.refusals():
            check_fingertip_exchange(self.name, self.state(), offset)

        def finish() -> DeviceError | None:
            self.fingertips = fingertips
            c.emit(self.name, "fingertips", f"{self.name}: fingertips {fingertips} mounted",
                   fingertips=fingertips)
            return None

        return self._start(1.0, finish)

    def _start(self, duration: float, finish: Callable[[], DeviceError | None]) -> Motion:
        c = self._c
        m = TimedMotion(self.name, c.time, duration, finish)
        c.timed.append(m)
        return m


class SimScrewdriver:
    """See :class:`engine.ports.Screwdriver` and the module docstring."""

    def __init__(self, core: CellCore) -> None:
        self._c = core
        self.name = next(t.name for t in core.rack.tools.values()
                         if t.tool_kind == "screwdriver")
        self.stiffness = float(core.cfg.section("screwdriver")["stiffness"])
        self.running = False
        self.torque = 0.0
        self.angle = 0.0
        self.last: ScrewResult | None = None
        #: The run's deviations (None: the nominal cell).
        self.variation: RunVariation | None = None
        #: Of the last fastening: head pulled in beyond nominal by the torque scatter [m],
        #: head seating height deviation [m].
        self.depth_ = 0.0
        self.seating_ = 0.0

    def state(self) -> ScrewdriverState:
        """Running flag, torque [N m] and angle [rad]."""
        return ScrewdriverState(self.running, self.torque, self.angle, self.last)

    def _torque_at(self, angle: float, cap: float) -> float:
        return float(min(max(angle - SEAT_ANGLE, 0.0) * self.stiffness, cap))

    def run(self, program: ScrewProgram) -> Motion:
        """Run ``program``; FAILS with a DeviceFault when the target is not reached."""
        c = self._c
        _check_usable(c, self.name, "run a program")
        if program.mode not in ("torque", "angle") or program.target <= 0 or \
                program.limit <= 0 or program.speed <= 0:
            raise DeviceError(f"{self.name}: expected mode torque|angle and positive target, "
                              f"limit and speed, got {program}", device=self.name)
        short = c.faults.take("screw_short", self.name)
        v = self.variation
        factor = 1.0 if v is None else v.torque_factor()
        self.seating_ = 0.0 if v is None else v.screw_seating()
        pitch = 0.0 if v is None else float(v.config.magnitudes["screw"]["pitch"])
        self.depth_ = 0.0
        if program.mode == "torque" and not short:
            self.depth_ = (factor - 1.0) * program.target / self.stiffness * pitch / (2 * np.pi)
        if program.mode == "torque":
            cap = 0.6 * program.target if short else np.inf
            needed = SEAT_ANGLE + program.target / self.stiffness
            final = min(needed, program.limit) if not short else program.limit
        else:
            cap = 0.6 * program.limit if short else np.inf
            final = program.target
        self.running = True
        self.angle = 0.0
        self.torque = 0.0

        def tick(elapsed: float) -> None:
            self.angle = min(elapsed * program.speed, final)
            self.torque = self._torque_at(self.angle, cap)

        def finish() -> DeviceError | None:
            self.running = False
            tick(final / program.speed)
            if program.mode == "torque":
                ok = self.torque >= program.target - 1e-9
                reason = "" if ok else (f"torque {self.torque:.2f} N m < target "
                                        f"{program.target:.2f} N m at the angle limit "
                                        f"{program.limit:.1f} rad")
            else:
                ok = self.torque <= program.limit
                reason = "" if ok else (f"torque {self.torque:.2f} N m above the limit "
                                        f"{program.limit:.2f} N m")
            self.last = ScrewResult(ok, self.torque, self.angle, reason)
            if ok:
                c.emit(self.name, "screw_done", f"{self.name}: fastened ({self.torque:.2f} N m, "
                                                f"{self.angle:.1f} rad)", torque=self.torque,
                       angle=self.angle)
                return None
            c.emit(self.name, "fault", f"{self.name}: {reason}", "error",
                   fault="screw_short" if short else "")
            return DeviceFault(f"{self.name}: the screw did not reach its target: {reason}",
                               device=self.name)

        m = TimedMotion(self.name, c.time, max(final / program.speed, 1e-3), finish, tick)
        c.timed.append(m)
        return m
