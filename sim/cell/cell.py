"""The simulated cell (:class:`engine.ports.Cell`) and its factory :func:`make_sim_cell`.

One PyBullet DIRECT client per cell; close it with :meth:`SimCell.close` or ``with``. The same
seed and the same calls give the same result (fixed step, fixed solver iterations,
``deterministicOverlappingPairs``, no wall clock anywhere).

Persistence across processes (each ``cell sim ...`` command is a fresh process):
:meth:`SimCell.sim_state` returns the mechanical state (rail, table, hexapod plates, arm, tool
changer, tools, gripper, current workpiece) as plain JSON types; :meth:`SimCell.restore` puts a
fresh cell into it.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from engine.capabilities import HexapodRoutes, MotionTelemetry, SeatReading, check_seed
from engine.errors import BadInput, DeviceError
from engine.events import DeviceEvent
from engine.interlocks import CHANGER
from engine.ports import Component, ComponentKind, FaultKind, MotionStatus, wait
from sim.conventions import pose7_from_transform, transform_from_pose7

from . import planning, reach
from .clock import SimClock
from .config import CellConfig, load_config, parse_config, variation_config
from .core import CellCore
from .devices.arm import SimArm
from .devices.frames import SimFrames
from .devices.passive import SimHexapod, SimRail, SimTable
from .devices.tool_changer import SimToolChanger
from .devices.tools import SimGripper, SimScrewdriver
from .devices.wrist import SimWrist
from .parts import PartRegistry
from .parts.rail import TRAVEL_CLEARANCE
from .poses import transform_from_euler, translation
from .recording import Telemetry, motion_telemetry
from .snapshot import Camera, write_png
from .stepper import Stepper
from .variation import (
    RunVariation,
    ToolKind,
    VariationConfig,
    draw_run_variation,
    frame_errors,
    seated_reading,
)

#: Peak joint speed of :meth:`SimCell.go_ready` [rad/s].
READY_SPEED = 0.8
#: Distance from the hard end stops that the usable rail range (``status()["rail"]["range"]``)
#: keeps [m]; the end-stop check trips within 2 mm of them.
RAIL_END_CLEARANCE = TRAVEL_CLEARANCE
#: Version of the :meth:`SimCell.sim_state` layout.
STATE_VERSION = 1


class SimCell:
    """The whole simulated cell; see :class:`engine.ports.Cell`.

    Parameters
    ----------
    config : CellConfig
    seed : int
        Seeds the error of the nominal component frames (``variation.calibration.frames``),
        IK restarts and the first run's variation (:meth:`reseed` draws another run's).
    frames_path : Path, optional
        JSON file the calibrated frames persist to.
    """

    def __init__(self, config: CellConfig, seed: int = 0, frames_path: Path | None = None
                 ) -> None:
        self.config = config
        self.name = config.name
        self._on_close: list[Callable[[], None]] = []
        self._core = CellCore(config, seed)
        c = self._core
        self._stepper = Stepper(c)
        self.clock = SimClock(lambda: c.time, self._stepper.advance)
        self.arm = SimArm(c)
        self.tool_changer = SimToolChanger(c)
        self.gripper = SimGripper(c)
        self.screwdriver = SimScrewdriver(c)
        self.hexapods = {name: SimHexapod(c, name) for name in c.parts.hexapods}
        self.rail = SimRail(c)
        self.table = SimTable(c)
        self.wrist = SimWrist(self.clock.now)
        station = transform_from_euler(config.section("fingertip_station")["pose"])
        #: The places the robot visits that are not parts: rack slots, fingertip station.
        self._places: list[tuple[str, ComponentKind, NDArray[np.float64]]] = (
            [(n, "rack_slot", pose7_from_transform(T)) for n, T in c.rack.slots().items()]
            + [("fingertip_station", "fingertip_station", pose7_from_transform(station))])
        self._variation_cfg = variation_config(config)
        comps = self.components()
        errors = frame_errors(self._variation_cfg, len(comps), np.random.default_rng(seed))
        self.frames = SimFrames({comp.name: pose7_from_transform(
            translation(err) @ transform_from_pose7(comp.coupling))
            for comp, err in zip(comps, errors, strict=True)}, frames_path)
        self._set_variation(draw_run_variation(self._variation_cfg, seed))

    # ------------------------------------------------------------ run variation
    def _set_variation(self, v: RunVariation) -> None:
        self.variation = v
        self._core.housings.set_variation(v)
        self.gripper.variation = v
        self.screwdriver.variation = v

    def use_variation(self, config: VariationConfig) -> None:
        """Draw the next runs' deviations with ``config`` instead of cell.yaml's
        ``variation:`` (from the next :meth:`reseed`; e.g. a benchmark with every source off)."""
        self._variation_cfg = config

    def reseed(self, seed: int) -> None:
        """Draw this run's tolerances and noise from ``seed`` (:mod:`sim.cell.variation`,
        :class:`engine.capabilities.Reseedable`); the housing is placed anew. The draw is
        journalled as the device event ``variation``. A seed outside [0, 2**63 - 1], or not
        an integer, raises BadInput (:func:`engine.capabilities.check_seed`)."""
        v = draw_run_variation(self._variation_cfg, check_seed(seed))
        self._set_variation(v)
        summary = v.summary()
        self._core.emit("cell", "variation", f"cell: run variation drawn from seed {seed} "
                        f"(housing off by {summary['housing_offset_mm']} mm)", **summary)

    def measure_seated(self, feature: str, datum: ArrayLike | None) -> SeatReading:
        """The measuring station's reading of part ``feature`` inserted last at the tool frame
        (or the screw fastened there), heights above the taught reference pose ``datum``
        (7,) of the nominal housing (:func:`sim.cell.variation.seated_reading`;
        :class:`engine.capabilities.MeasuringStation`)."""
        c = self._core
        v = self.variation
        mounted = c.rack.tools.get(c.rack.mounted_name)
        kind: ToolKind = "screwdriver" if mounted is not None and \
            mounted.tool_kind == "screwdriver" else "gripper"
        if kind == "gripper":
            part2tool, slip = self.gripper.grasp_
            depth, seating = 0.0, 0.0
        else:
            part2tool, slip = np.eye(4), 0.0
            depth, seating = self.screwdriver.depth_, self.screwdriver.seating_
        datum2world = None if datum is None else transform_from_pose7(datum)
        return seated_reading(feature, kind, c.tool2world(), datum2world,
                              c.housings.delta2world(), part2tool, slip,
                              v.dimension(feature) + seating, depth, v.station_noise(),
                              v.config.insertion)

    # ------------------------------------------------------------ lifetime
    def close(self) -> None:
        """Disconnect the physics client (then call the :meth:`on_close` callbacks)."""
        self._core.world.close()
        callbacks, self._on_close = self._on_close, []
        for fn in callbacks:
            fn()

    def on_close(self, fn: Callable[[], None]) -> None:
        """Call ``fn()`` once when the cell is closed (e.g. to release its owner lock)."""
        self._on_close.append(fn)

    def __enter__(self) -> SimCell:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    # ------------------------------------------------------------ the port
    def components(self) -> list[Component]:
        """Everything the robot can couple to or visit, with its current coupling pose."""
        parts = self._core.parts
        out = [parts.rail.component(), parts.table.component()]
        out += [h.component() for h in parts.hexapods.values()]
        out += [t.component() for t in parts.rack.tools.values()]
        out += [Component(n, kind, pose.copy()) for n, kind, pose in self._places]
        out += [t.component() for t in parts.trolleys.values()]
        return out

    def drain_events(self) -> list[DeviceEvent]:
        """Device events since the last call, oldest first."""
        out, self._core.events = self._core.events, []
        return out

    def safe_stop(self) -> None:
        """Stop the arm, engage every brake and plunger that can be engaged; never raises."""
        with contextlib.suppress(DeviceError):
            self.arm.stop()
        self._core.engage_all_brakes()
        self._core.emit("cell", "safe_stop", "cell: safe stop (arm holding, brakes engaged)")

    def inject_fault(self, kind: FaultKind, device: str = "", *, count: int = 1) -> None:
        """Make the next ``count`` matching actions fail."""
        self._core.faults.inject(kind, device, count)
        self._core.emit("cell", "fault_injected", f"cell: {kind} armed for {device or 'any'} "
                                                 f"x{count}", fault=kind, device=device,
                       count=count)

    def status(self) -> dict[str, Any]:
        """JSON-serialisable snapshot of every device."""
        c = self._core
        rack = c.rack
        arm = self.arm.state()
        tc = self.tool_changer.state()
        rail = self.rail.state()
        table = self.table.state()
        hexa = {}
        for n, h in self.hexapods.items():
            s = h.state()
            hexa[n] = {"brakes_engaged": s.brakes_engaged, "top_pose": s.top_pose.tolist(),
                       "leg_lengths": s.leg_lengths.tolist(), "min_margin": s.min_margin}
        g = self.gripper.state()
        sd = self.screwdriver.state()
        return {
            "name": self.name, "time": c.time,
            "mode": "dynamic" if c.dynamic else "kinematic",
            "arm": {"q": arm.q.tolist(), "tool_pose": arm.tool_pose.tolist(),
                    "tau": arm.tau.tolist(), "moving": arm.moving,
                    "gravity_compensation": arm.gravity_compensation,
                    "protective_stop": arm.protective_stop,
                    "ready_q": self.ready_configuration.tolist(),
                    "rest_q": [list(map(float, c.cfg.section("robot")["home"])),
                               self.ready_configuration.tolist()]},
            "tool_changer": {"locked": tc.locked, "air": tc.air, "attached": tc.attached},
            "rail": {"position": rail.position, "brakes_engaged": rail.brakes_engaged,
                     "range": [RAIL_END_CLEARANCE, c.parts.rail.length - RAIL_END_CLEARANCE],
                     "axis": c.scene.rail2world[:3, 0].tolist(),
                     "stations": [float(x) for x in (c.cfg.section("rail").get("stations")
                                                     or [c.cfg.section("rail")["position"]])]},
            "table": {"angle": table.angle, "index": table.index,
                      "plungers_engaged": table.plungers_engaged,
                      "index_angles": list(c.parts.table.indices),
                      "centre": c.scene.table_centre2world[:3, 3].tolist(),
                      "axis": c.scene.table_centre2world[:3, 2].tolist()},
            "hexapods": hexa, "workpiece": c.housings.workpiece,
            "gripper": {"width": g.width, "holding": g.holding, "fingertips": g.fingertips},
            "screwdriver": {"running": sd.running, "torque": sd.torque, "angle": sd.angle},
            "tools": {n: {"slot": f"slot_{n}", "docked": t.docked, "kind": t.tool_kind}
                      for n, t in rack.tools.items()},
            "tool_mounted": rack.mounted_name, "faults_pending": c.faults.pending(),
        }

    # ------------------------------------------------------ sim extras
    def go_ready(self, speed: float = READY_SPEED) -> float:
        """Minimum-jerk joint motion (through the arm port) to the ready configuration
        (``RobotModel.home``), peak joint speed ``speed`` [rad/s]; returns its duration [s].

        Programs made of straight Cartesian lines start well from there: far from the joint
        limits, with the wrist free to turn either way.
        """
        q0 = self.arm.state().q
        q1 = self.ready_configuration
        if float(np.max(np.abs(q1 - q0))) < 1e-3:
            return 0.0
        duration = max(1.0, 1.875 * float(np.max(np.abs(q1 - q0))) / speed)
        t = np.linspace(0.0, duration, int(duration / 0.02) + 1)
        u = t / duration
        s = u ** 3 * (10.0 - 15.0 * u + 6.0 * u * u)
        motion = self.arm.follow_joint_trajectory(t, q0 + s[:, None] * (q1 - q0))
        status = wait(motion, self.clock, duration + 2.0)
        if status is not MotionStatus.SUCCEEDED:
            raise motion.error or DeviceError(f"arm: the move to the ready configuration "
                                              f"ended {status.value}", device="arm")
        return duration

    def record(self, on: bool = True) -> Telemetry | None:
        """Start (a fresh) or stop recording dynamic-step telemetry; returns the record."""
        stepper = self._stepper
        if on:
            stepper.telemetry = Telemetry()
            return stepper.telemetry
        tel, stepper.telemetry = stepper.telemetry, None
        return tel

    def start_recording(self) -> None:
        """Start a fresh recording (:class:`engine.capabilities.MotionRecorder`)."""
        self.record(True)

    def stop_recording(self) -> MotionTelemetry | None:
        """Stop recording; the samples with the torque and leg-length limits."""
        tel = self.record(False)
        return None if tel is None else motion_telemetry(tel, self._core.effort,
                                                         self._core.parts.hexapods.values())

    def reachable(self, poses: ArrayLike) -> NDArray[np.bool_]:
        """Whether the arm reaches each tool-frame pose (K, 7), world frame, from where its
        base is (:func:`sim.cell.reach.reachable`)."""
        return reach.reachable(self._core, poses)

    @property
    def workpiece(self) -> str:
        """The workpiece of the installed layout the hexapods' top plates are set for."""
        return self._core.housings.workpiece

    def set_workpiece(self, name: str) -> None:
        """Record that the plates hold ``name`` now and put its housing on them."""
        self._core.housings.set_workpiece(name)

    def layout_poses(self) -> dict[str, dict[str, NDArray[np.float64]]]:
        """Each workpiece's top-plate pose of each hexapod, world frame
        (:func:`sim.cell.planning.layout_poses`)."""
        return planning.layout_poses(self._core.scene)

    def plan_hexapods(self, goal: str, solution: Path | None = None) -> HexapodRoutes:
        """Routes of every top plate from where it is now to ``goal`` (3.23), see
        :func:`sim.cell.planning.plan_hexapods`."""
        measured = {n: h.state().top_pose for n, h in self.hexapods.items()}
        return planning.plan_hexapods(self._core.scene, measured, goal, solution)

    def plan_plate(self, hexapod: str, goal: ArrayLike) -> HexapodRoutes:
        """The route of ``hexapod``'s top plate from where it is to ``goal`` (world (7,)), see
        :func:`sim.cell.planning.plan_plate`."""
        if hexapod not in self.hexapods:
            raise BadInput(f"no hexapod {hexapod!r}; the cell has {sorted(self.hexapods)}")
        return planning.plan_plate(self._core.scene, hexapod,
                                   self.hexapods[hexapod].state().top_pose,
                                   np.asarray(goal, dtype=np.float64))

    def plan_document(self, start: str, goal: str) -> dict[str, Any]:
        """The installed layout's plan ``start`` -> ``goal`` as plain JSON, see
        :func:`sim.cell.planning.plan_document`."""
        return planning.plan_document(self._core.scene, start, goal)

    @property
    def parts(self) -> PartRegistry:
        """The part models by coupling name (:mod:`sim.cell.parts`): rail, table, hexapods,
        tools, trolleys, with the latch and the rack (for tests, benchmarks and tools that
        study the simulation; the ports are the way to drive the cell)."""
        return self._core.parts

    @property
    def ready_configuration(self) -> NDArray[np.float64]:
        """The arm's ready configuration q (7,) [rad] (``RobotModel.home``, :meth:`go_ready`)."""
        return self._core.model.home.copy()

    def joint_positions(self) -> NDArray[np.float64]:
        """The arm's joint positions q (7,) [rad], read straight from the simulation (cheaper
        than ``arm.state()``, which also computes torques and the tool pose)."""
        return self._core.robot.joint_positions()

    @property
    def physics_steps(self) -> int:
        """Physics steps taken so far (0 while only the kinematic fast path ran)."""
        return self._stepper.n_steps

    def snapshot(self, path: str | Path, width: int = 320, height: int = 240,
                 camera: Camera | None = None) -> dict[str, float]:
        """Render the cell to a PNG (TinyRenderer); returns timings in ms."""
        for h in self._core.parts.hexapods.values():
            h.update_legs()
        return write_png(self._core.cid, path, width, height, camera)

    def sim_state(self) -> dict[str, Any]:
        """The mechanical state as plain JSON types (module docstring)."""
        c = self._core
        parts = c.parts
        q, _ = c.robot.joint_states()
        return {
            "version": STATE_VERSION, "time": c.time,
            "rail": parts.rail.to_state(),
            "table": parts.table.to_state(),
            "hexapods": {n: h.to_state() for n, h in parts.hexapods.items()},
            "arm": {"q": q.tolist()},
            "tool_changer": c.latch.to_state(),
            "tool_mounted": c.rack.mounted_name,
            "gripper": {"width": self.gripper.width, "holding": c.rack.holding,
                        "fingertips": self.gripper.fingertips},
            "parts": c.rack.part_poses(),
            "workpiece": c.housings.workpiece,
        }

    def restore(self, state: dict[str, Any]) -> None:
        """Put this (fresh) cell into a :meth:`sim_state` (raises BadInput if malformed)."""
        c = self._core
        parts = c.parts
        if not isinstance(state, dict) or state.get("version") != STATE_VERSION:
            raise BadInput(f"sim state: expected version {STATE_VERSION}, got "
                           f"{state.get('version') if isinstance(state, dict) else state!r}; "
                           f"delete sim_state.json to start from cell.yaml")
        try:
            c.time = float(state["time"])
            parts.rail.restore_state(state["rail"])
            parts.table.restore_state(state["table"])
            for n, hs in state["hexapods"].items():
                parts.hexapods[n].restore_state(hs)
            c.robot.reset_joints(np.asarray(state["arm"]["q"], dtype=np.float64))
            c.rack.restore_part_poses(state["parts"])
            c.housings.workpiece = str(state["workpiece"])
            c.latch.air = bool(state["tool_changer"]["air"])
            self.gripper.width = float(state["gripper"]["width"])
            self.gripper.fingertips = str(state["gripper"]["fingertips"])
            c.rack.holding = str(state["gripper"]["holding"])
            tc = state["tool_changer"]
        except (KeyError, TypeError, ValueError) as exc:
            raise BadInput(f"sim state: malformed ({exc!r}); delete sim_state.json to start "
                           f"from cell.yaml") from None
        c.housings.place()
        if tc["locked"]:
            tool = c.rack.tools.get(str(state.get("tool_mounted", "")))
            if tool is not None and tc["attached"] == tool.name:
                # the tool sits on the flange wherever the arm is (sim_state keeps no tool pose)
                c.latch.couple(tool, c.tool2world())
                c.latch.close()
            else:
                was_air = c.latch.air
                c.latch.air = True
                self.tool_changer.lock()
                c.latch.air = was_air
                c.robot.reset_joints(np.asarray(state["arm"]["q"], dtype=np.float64))
            c.follow_attachments()
            if c.latch.attached != tc["attached"]:
                raise BadInput(f"sim state: expected the tool changer latched onto "
                               f"{tc['attached'] or 'nothing'}, got "
                               f"{c.latch.attached or 'nothing'}; delete sim_state.json to "
                               f"start from cell.yaml")
        c.events.clear()
        c.emit(CHANGER, "restored", "cell: state restored")
        c.events.clear()


def make_sim_cell(config: CellConfig | dict[str, Any] | str | Path | None = None,
                  seed: int = 0, *, state: dict[str, Any] | None = None,
                  frames_path: Path | None = None) -> SimCell:
    """Build the simulated cell.

    Parameters
    ----------
    config : CellConfig, mapping, path of a ``cell.yaml``, or None
        None: the default cell (:data:`sim.cell.config.DEFAULTS`).
    seed : int
        Determinism seed.
    state : dict, optional
        A :meth:`SimCell.sim_state` to restore.
    frames_path : Path, optional
        Where calibrated frames persist (JSON).
    """
    if isinstance(config, CellConfig):
        cfg = config
    elif isinstance(config, str | Path):
        cfg = load_config(config)
    else:
        cfg = parse_config(config)
    cell = SimCell(cfg, seed, frames_path)
    if state is not None:
        cell.restore(state)
    return cell
