"""The scripted fake cell: every protocol of :mod:`engine.ports` on a kinematic model.

A **test double** for the engine, not a simulator: no dynamics and no collision geometry. The
arm follows :mod:`engine.fake.kinematics` (a linear joints-to-pose map); passive parts move
exactly with the flange while latched and free. It enforces every interlock of
:mod:`engine.interlocks` by calling its checks, makes the cell safe after a fault or protective
stop, records device events (a refusal too), and fails on demand
(:meth:`FakeCell.inject_fault`). Time is lazy (see :mod:`engine.fake.world`): with a
:class:`~engine.clock.ManualClock` every run is deterministic.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..capabilities import HexapodPlanner, HexapodRoutes
from ..clock import ManualClock
from ..errors import BadInput
from ..events import DeviceEvent, WristInput
from ..ports import (
    FAULT_KINDS,
    Arm,
    Cell,
    Clock,
    Component,
    ComponentFrames,
    FaultKind,
    Gripper,
    Hexapod,
    Rail,
    RotaryTable,
    Screwdriver,
    ToolChanger,
    WristInputs,
)
from .arm import FakeArm
from .config import FakeCellConfig, default_fake_cell_config
from .inputs import FakeFrames, FakeWrist
from .layouts import FakeLayouts, plate_route
from .passive import FakeHexapod, FakeRail, FakeTable
from .tools import FakeGripper, FakeScrewdriver, FakeToolChanger
from .world import FakeWorld


def _round(values: Any) -> list[float]:
    return [round(float(v), 6) for v in np.asarray(values).ravel()]


class FakeCell:
    """The whole fake cell (implements :class:`engine.ports.Cell`).

    Parameters
    ----------
    config : FakeCellConfig, optional
        Layout; :func:`~engine.fake.config.default_fake_cell_config` when None.
    clock : Clock, optional
        A fresh :class:`~engine.clock.ManualClock` when None.
    """

    def __init__(self, config: FakeCellConfig | None = None, clock: Clock | None = None) -> None:
        self.config = config if config is not None else default_fake_cell_config()
        self.clock: Clock = clock if clock is not None else ManualClock()
        self._w = FakeWorld(self.config, self.clock)
        self.name = self.config.name
        # Typed as the ports (protocol attributes are invariant), so FakeCell is a Cell.
        self.arm: Arm = FakeArm(self._w)
        self.tool_changer: ToolChanger = FakeToolChanger(self._w)
        self.gripper: Gripper = FakeGripper(self._w)
        self.screwdriver: Screwdriver = FakeScrewdriver(self._w)
        self.hexapods: Mapping[str, Hexapod] = {n: FakeHexapod(self._w, n)
                                                for n in self._w.hexapods}
        self.rail: Rail = FakeRail(self._w)
        self.table: RotaryTable = FakeTable(self._w)
        self._wrist = FakeWrist(self.clock)
        self.wrist: WristInputs = self._wrist
        self.frames: ComponentFrames = FakeFrames({c.name: c.coupling
                                                   for c in self._w.components()})
        self._layouts = FakeLayouts({n: h.state().top_pose for n, h in self.hexapods.items()})

    # -- HexapodPlanner (engine.capabilities) ----------------------------------------------
    @property
    def workpiece(self) -> str:
        """The workpiece the plates were last set for."""
        return self._layouts.workpiece

    def layout_poses(self) -> dict[str, dict[str, NDArray[np.float64]]]:
        """X07 and X82 top-plate poses of each hexapod (:mod:`engine.fake.layouts`)."""
        return {w: {n: p.copy() for n, p in poses.items()}
                for w, poses in self._layouts.layouts.items()}

    def set_workpiece(self, name: str) -> None:
        """Record that the plates hold ``name``."""
        self._layouts.set_workpiece(name)

    def plan_hexapods(self, goal: str, solution: Path | None = None) -> HexapodRoutes:
        """Routes from the measured top plates to ``goal``'s layout."""
        states = {n: h.state() for n, h in self.hexapods.items()}
        return self._layouts.plan({n: s.top_pose for n, s in states.items()},
                                  {n: s.min_margin for n, s in states.items()}, goal, solution)

    def plan_plate(self, hexapod: str, goal: ArrayLike) -> HexapodRoutes:
        """A straight, leg-checked route of one top plate (:func:`engine.fake.layouts.
        plate_route`)."""
        if hexapod not in self._w.hexapods:
            raise BadInput(f"no hexapod {hexapod!r}; the cell has {sorted(self._w.hexapods)}")
        h = self._w.hexapods[hexapod]
        return plate_route(hexapod, h.top, np.asarray(goal, dtype=np.float64), h.margin)

    def plan_document(self, start: str, goal: str) -> dict[str, Any]:
        """The plan ``start`` -> ``goal`` between the two layouts as plain JSON."""
        return self._layouts.document(start, goal)

    def press(self, which: WristInput, value: bool | None = None, *, source: str = "script",
              user: str = "") -> None:
        """Press a wrist button, or flip a switch (``value`` None) or set it (scripts and
        tests stand in for the operator)."""
        self._wrist.press(which, value, source=source, user=user)

    def components(self) -> list[Component]:
        """Everything the robot can couple to, with its current coupling pose."""
        self._w.sync()
        return self._w.components()

    def drain_events(self) -> list[DeviceEvent]:
        """Device events since the last call, oldest first."""
        self._w.sync()
        out, self._w.events = self._w.events, []
        return out

    def safe_stop(self) -> None:
        """Stop the arm, engage every brake and plunger that can be engaged; never raises."""
        w = self._w
        w.sync()
        if w.arm_job is not None:
            from ..ports import MotionStatus
            w.stop_arm(w.arm_job, MotionStatus.STOPPED)
        w.make_safe()
        w.emit("cell", "safe_stop", "Safe stop: arm holding, brakes and plungers engaged "
                                    "where possible", "warning", stuck=sorted(w.stuck))

    def inject_fault(self, kind: FaultKind, device: str = "", *, count: int = 1) -> None:
        """Make the next ``count`` matching actions fail.

        ``lock_fails`` (tool_changer.lock), ``brake_fails`` (engage_brakes / engage_plungers of
        ``device``: "rail", "table", a hexapod name, or any when ""), ``gripper_slips``
        (gripper.close with a part), ``screw_short`` (screwdriver.run), ``collision`` (the next
        arm motion stops half-way with a DeviceFault and a protective stop).
        """
        if kind not in FAULT_KINDS:
            raise BadInput(f"Unknown fault {kind!r}; expected one of {list(FAULT_KINDS)}")
        if int(count) < 1:
            raise BadInput(f"Expected count >= 1, got {count}")
        self._w.faults.append([kind, device, int(count)])
        self._w.emit("cell", "fault_injected", f"Fault {kind} armed for {device or 'any device'}"
                                               f" ({count}x)", "warning")

    def status(self) -> dict[str, Any]:
        """JSON-serialisable snapshot of every device (keys documented in
        tests/cell_contract/README.md)."""
        w = self._w
        w.sync()
        arm = self.arm.state()
        g = self.gripper.state()
        s = self.screwdriver.state()
        res = s.last_result
        return {
            "name": self.name, "time": float(self.clock.now()), "implementation": "fake",
            "arm": {"q": _round(arm.q), "tool_pose": _round(arm.tool_pose),
                    "gravity_compensation": arm.gravity_compensation, "moving": arm.moving,
                    "protective_stop": arm.protective_stop},
            "tool_changer": {"locked": w.locked, "air": w.air, "attached": w.attached},
            "gripper": {"width": g.width, "holding": g.holding, "fingertips": g.fingertips},
            "screwdriver": {"running": s.running, "torque": s.torque, "angle": s.angle,
                            "last_result": None if res is None else {
                                "ok": res.ok, "torque": res.torque, "angle": res.angle,
                                "reason": res.reason}},
            "rail": {"position": w.rail_position, "brakes_engaged": w.rail_brakes,
                     "range": list(self.config.rail_range), "axis": _round(w.rail_axis)},
            "table": {"angle": w.table_angle, "index": w.table_index(),
                      "plungers_engaged": w.plungers,
                      "index_angles": [float(a) for a in self.config.index_angles],
                      "centre": _round(w.table_centre), "axis": _round(w.table_axis)},
            "hexapods": {n: {"brakes_engaged": h.brakes, "top_pose": _round(h.top),
                             "leg_lengths": _round(h.leg_lengths(h.top)),
                             "leg_range": [h.leg_min, h.leg_max],
                             "min_margin": h.margin(h.top)} for n, h in w.hexapods.items()},
            "tools": {n: {"slot": w.tool_slot[n],
                          "docked": w.aligned(w.tool_pose[n], w.slot_pose[w.tool_slot[n]])
                          and w.attached != n}
                      for n in w.tool_pose},
            "parts": {n: _round(p) for n, p in w.part_pose.items()},
            "faults_armed": [{"kind": k, "device": d, "count": c} for k, d, c in w.faults],
            "stuck": sorted(w.stuck),
        }


def _conforms(cell: FakeCell) -> tuple[Cell, HexapodPlanner]:
    """Static check (mypy): FakeCell implements the Cell protocol and plans its hexapods."""
    return cell, cell


def default_fake_cell(clock: Clock | None = None) -> FakeCell:
    """The default fake cell on a fresh :class:`~engine.clock.ManualClock`."""
    return FakeCell(default_fake_cell_config(), clock)
