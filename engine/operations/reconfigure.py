"""Reconfiguring the cell by hand: ``cell init`` and ``cell sim rail|table|hexapods|status|
snapshot``, each written once over the ports and the cell's optional capabilities.

Each command runs a program of :mod:`engine.programs` (written against the ports) and reports
the checks it made, every one a :class:`~engine.programs.CheckRecord` (value against limit;
``margin >= 0`` passes), besides the program's own:

* :func:`move_rail`: the peak joint torque while the base slid (a :class:`~engine.
  capabilities.MotionRecorder` cell) and the clearance to the rail's end stops;
* :func:`turn_table`: that the arm reaches the handle all along the turn (a
  :class:`~engine.capabilities.ReachChecker` cell; refused before anything moves) and the
  peak joint torque;
* :func:`reconfigure_hexapods`: the plates' routes from the current workpiece to another one
  of the installed layout (a :class:`~engine.capabilities.HexapodPlanner` cell, thesis 3.23)
  with their planned margins, the reach of the couplings along them, the peak torque and
  the smallest limit margin measured every step;
* :func:`cell_status` and :func:`render`: the margins of the current state, the render time.

A program starts from the arm's ready configuration when the cell has one
(:class:`~engine.capabilities.ReadyPose`). The wall clock, used only to report the real-time
factor, is injectable (``wall``). The figures of a recorded motion are drawn by a ``plotter``
the caller passes (the simulation's plots), so that this module draws nothing itself.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import programs
from ..behaviours.examples import install_examples
from ..capabilities import (
    Closeable,
    HexapodPlanner,
    MotionRecorder,
    MotionTelemetry,
    Persistable,
    ReachChecker,
    ReadyPose,
    Renderer,
)
from ..errors import BadInput, DeviceError
from ..ports import Cell
from ..programs import CheckRecord, ProgramReport
from ..programs.moves import compose_poses, find_component, invert_pose
from ..programs.passive import rotated_about
from ..store import SkillStore
from ..workspace import Workspace

#: Render + write time budget of a snapshot (issue 5) [ms].
SNAPSHOT_BUDGET_MS = 100.0
#: Samples of the table handle's path whose reach is checked before a turn.
HANDLE_SAMPLES = 7

FloatArray = NDArray[np.float64]
WallClock = Callable[[], float]
#: Draws a recorded motion into a PNG file.
Plotter = Callable[[MotionTelemetry, Path], object]


def upper(name: str, value: float, limit: float, unit: str = "") -> CheckRecord:
    """A check ``value <= limit``."""
    return CheckRecord(name, float(value), float(limit), float(limit) - float(value), unit)


def lower(name: str, value: float, limit: float, unit: str = "") -> CheckRecord:
    """A check ``value >= limit``."""
    return CheckRecord(name, float(value), float(limit), float(value) - float(limit), unit)


def _check_dict(c: CheckRecord) -> dict[str, Any]:
    return {"name": c.name, "value": c.value, "limit": c.limit, "margin": c.margin,
            "unit": c.unit, "ok": c.ok}


# ------------------------------------------------------------------ checks
def rail_clearance(status: dict[str, Any]) -> CheckRecord:
    """Distance of the carriage from the nearer end of the usable rail range."""
    lo, hi = status["rail"]["range"]
    pos = status["rail"]["position"]
    return lower("rail end-stop clearance", min(pos - lo, hi - pos), 0.0, "m")


def torque_checks(tel: MotionTelemetry | None) -> list[CheckRecord]:
    """The joint whose recorded torque came nearest its limit (none without samples)."""
    if tel is None or not len(tel.tau):
        return []
    tau = np.abs(tel.tau).max(axis=0)
    k = int(np.argmax(tau / tel.tau_limit))
    return [upper(f"peak joint torque (joint {k + 1}) during dynamics", float(tau[k]),
                  float(tel.tau_limit[k]), "N m")]


def reach_check(cell: Cell, what: str, poses: ArrayLike) -> list[CheckRecord]:
    """How many tool-frame targets (K, 7) the arm cannot reach from where its base is (no
    check for a cell that cannot tell: not a :class:`~engine.capabilities.ReachChecker`).

    Raises
    ------
    DeviceError
        When any, naming the rail position and what to do.
    """
    if not isinstance(cell, ReachChecker):
        return []
    targets = np.asarray(poses, dtype=np.float64).reshape(-1, 7)
    missed = int(np.count_nonzero(~np.asarray(cell.reachable(targets), dtype=bool)))
    check = upper(f"{what}: targets out of reach", missed, 0, "")
    if missed:
        raise DeviceError(f"{what}: {missed} of {len(targets)} target(s) are out of the arm's "
                          f"reach from rail position {cell.rail.state().position:.3f} m; "
                          f"move the rail first (cell sim rail --to X)", device="arm")
    return [check]


def handle_path(cell: Cell, index: int) -> FloatArray | None:
    """Poses (HANDLE_SAMPLES, 7) of the table handle's coupling from the table's angle now to
    index ``index``, or None when there is no such index (the program then refuses)."""
    st = cell.status()["table"]
    angles = [float(a) for a in st["index_angles"]]
    if not 0 <= index < len(angles):
        return None
    axis = np.asarray(st["axis"], dtype=np.float64)
    turn = np.linspace(0.0, angles[index] - cell.table.state().angle, HANDLE_SAMPLES)
    handle = find_component(cell, kind="table_handle").coupling
    return rotated_about(np.asarray(handle, dtype=np.float64),
                         np.asarray(st["centre"], dtype=np.float64),
                         axis / np.linalg.norm(axis), turn)


def coupling_targets(cell: Cell, plan: programs.HexapodPlan) -> FloatArray:
    """Poses (3 H, 7) of each planned hexapod's coupling at the start, middle and end of its
    carry (the plate poses composed with the coupling's pose on the plate now)."""
    out = []
    for name, (_, poses) in plan.items():
        top = cell.hexapods[name].state().top_pose
        coupling = find_component(cell, kind="hexapod", name=name).coupling
        top2coupling = compose_poses(invert_pose(top), coupling)
        p = np.asarray(poses, dtype=np.float64)
        out.append(compose_poses(p[[0, len(p) // 2, -1]], top2coupling))
    return np.concatenate(out) if out else np.zeros((0, 7))


# ------------------------------------------------------------------ running
def go_ready(cell: Cell) -> float:
    """Move the arm to its ready configuration before a program, unless it is latched or
    stopped (the program then refuses with its own message) or the cell has none."""
    if cell.arm.state().protective_stop or cell.tool_changer.state().attached:
        return 0.0
    if isinstance(cell, ReadyPose):
        return cell.go_ready()
    t0 = cell.clock.now()
    programs.moves.go_ready(cell)          # a served cell: its ready_q, by a joint move
    return cell.clock.now() - t0


class _Recording:
    """Times one program on the cell and the wall clock and records its dynamics."""

    def __init__(self, cell: Cell, wall: WallClock) -> None:
        self.cell, self.wall = cell, wall
        self.telemetry: MotionTelemetry | None = None
        self.wall_seconds = self.sim_seconds = 0.0
        self._t0, self._s0 = wall(), cell.clock.now()
        if isinstance(cell, MotionRecorder):
            cell.start_recording()

    def stop(self) -> MotionTelemetry | None:
        self.wall_seconds = self.wall() - self._t0
        self.sim_seconds = self.cell.clock.now() - self._s0
        if isinstance(self.cell, MotionRecorder):
            self.telemetry = self.cell.stop_recording()
        return self.telemetry


def _result(cell: Cell, report: ProgramReport | None, checks: list[CheckRecord], wall: float,
            sim_time: float, extra: dict[str, Any]) -> dict[str, Any]:
    if report is not None:
        checks = list(report.checks) + checks
    return {"report": None if report is None else report.to_dict(),
            "checks": [_check_dict(c) for c in checks], "sim_seconds": sim_time,
            "wall_seconds": wall, "real_time_factor": sim_time / wall if wall > 0 else None,
            "status": cell.status(), **extra}


def move_rail(cell: Cell, position: float, *, plot: Path | None = None,
              plotter: Plotter | None = None, wall: WallClock = time.perf_counter
              ) -> dict[str, Any]:
    """Push the base along the rail to ``position`` [m] (:func:`engine.programs.move_rail`).

    Returns
    -------
    dict
        ``report`` (the program's), ``checks`` (the program's, peak torque, end-stop
        clearance), ``sim_seconds``, ``wall_seconds``, ``real_time_factor``, ``status`` and
        ``plot``: ``plotter(telemetry, plot)`` drew the joint torques (Fig. 2.5d) there when
        both are given and dynamics were recorded (also after a failed push).
    """
    rec = _Recording(cell, wall)
    try:
        go_ready(cell)
        report = programs.move_rail(cell, position)
    finally:
        tel = rec.stop()
        if plot is not None and plotter is not None and tel is not None and len(tel.t):
            plotter(tel, plot)
    checks = torque_checks(tel)
    checks.append(rail_clearance(cell.status()))
    return _result(cell, report, checks, rec.wall_seconds, rec.sim_seconds,
                   {"plot": None if plot is None else str(plot)})


def turn_table(cell: Cell, index: int, *, wall: WallClock = time.perf_counter
               ) -> dict[str, Any]:
    """Turn the table to ``index`` (:func:`engine.programs.turn_table`), refused before
    anything moves when the arm cannot follow the handle; the keys of :func:`move_rail`
    without ``plot``."""
    path = handle_path(cell, index) if isinstance(cell, ReachChecker) else None
    checks = [] if path is None else reach_check(cell, "table handle along the turn", path)
    rec = _Recording(cell, wall)
    try:
        go_ready(cell)
        report = programs.turn_table(cell, index)
    finally:
        tel = rec.stop()
    checks += torque_checks(tel)
    return _result(cell, report, checks, rec.wall_seconds, rec.sim_seconds, {})


def reconfigure_hexapods(cell: Cell, workpiece: str, *, solution: Path | None = None,
                         plot: Path | None = None, plotter: Plotter | None = None,
                         wall: WallClock = time.perf_counter) -> dict[str, Any]:
    """Reconfigure every hexapod for ``workpiece`` along the via-T0 routes (3.23) of the
    installed layout (or of the layout file ``solution`` with the installed bases), by
    :func:`engine.programs.reconfigure_hexapods`; then the cell holds ``workpiece``.

    Returns
    -------
    dict
        The keys of :func:`move_rail` (``report`` None when the plates are there already),
        ``from``, ``to``, ``routes`` (the route of each hexapod, when they move) and ``plot``
        (the leg lengths along the carries, drawn by ``plotter``; None when nothing moved).

    Raises
    ------
    BadInput
        For a cell that cannot plan its hexapods, an unknown workpiece, a layout whose bases
        are not the installed ones, or no valid route.
    """
    if not isinstance(cell, HexapodPlanner):
        raise BadInput(f"expected a cell that knows its fixture layout and plans its hexapods, "
                       f"got {type(cell).__name__}; use the simulated cell")
    routes = cell.plan_hexapods(workpiece, solution)
    checks = [upper("solution bases vs installed bases", routes.base_offset,
                    routes.base_tolerance, "m")]
    info: dict[str, Any] = {"from": routes.start, "to": routes.goal}
    plan = routes.plan
    if not plan:
        t0 = wall()
        return _result(cell, None, checks, wall() - t0, 0.0, {**info, "plot": None})
    info["routes"] = dict(routes.routes)
    checks += [lower(f"{name}: planned path margin", routes.margins[name], 0.0, "m or rad")
               for name in plan]
    checks += reach_check(cell, "hexapod couplings along the plan", coupling_targets(cell, plan))
    rec = _Recording(cell, wall)
    try:
        go_ready(cell)
        report = programs.reconfigure_hexapods(cell, plan)
    finally:
        tel = rec.stop()
        if tel is not None:
            checks += torque_checks(tel)
            checks += [lower(f"{name}: smallest limit margin measured every step", m, 0.0,
                             "m or rad") for name, m in sorted(tel.min_margin.items())]
            if plot is not None and plotter is not None and tel.legs:
                plotter(tel, plot)
    cell.set_workpiece(workpiece)
    return _result(cell, report, checks, rec.wall_seconds, rec.sim_seconds,
                   {**info, "plot": None if plot is None else str(plot)})


def load_program(store: SkillStore, name: str) -> tuple[programs.taught.TaughtProgram, int]:
    """The taught reconfiguration program ``name`` and its version (NotFound when missing,
    BadInput when the entry is another kind)."""
    skill = store.get(name)
    if skill.kind != "reconfiguration":
        raise BadInput(f"skill {name!r} is a {skill.kind}, not a taught reconfiguration "
                       f"program; teach one on the console's Teach screen (program mode)")
    return programs.taught.program_from_payload(skill.payload, f"skill {name!r}"), skill.version


def run_program(cell: Cell, store: SkillStore, name: str, *,
                wall: WallClock = time.perf_counter) -> dict[str, Any]:
    """Run the taught reconfiguration program ``name`` (thesis 3.2,
    :func:`engine.programs.taught.run_taught`) from the ready configuration; the keys of
    :func:`move_rail` without ``plot``, plus ``program`` (name, version, part, target and the
    generated steps)."""
    taught, version = load_program(store, name)
    if taught.part_kind == "table" and isinstance(cell, ReachChecker):
        path = handle_path(cell, int(taught.final_index or 0))
        checks = [] if path is None else reach_check(cell, "table handle along the turn", path)
    else:
        checks = []
    rec = _Recording(cell, wall)
    try:
        go_ready(cell)
        report = programs.taught.run_taught(cell, taught, name=f"{name} v{version}")
    finally:
        tel = rec.stop()
    checks += torque_checks(tel)
    if taught.part_kind == "rail":
        checks.append(rail_clearance(cell.status()))
    info = {"name": name, "version": version, "part": taught.part, "target": taught.target(),
            "steps": taught.lines()}
    return _result(cell, report, checks, rec.wall_seconds, rec.sim_seconds, {"program": info})


# ------------------------------------------------------------------ looking
def render(cell: Cell, out: Path, width: int, height: int) -> dict[str, Any]:
    """Draw the cell into the PNG ``out``; its timings, size and the checks on them."""
    if not isinstance(cell, Renderer):
        raise BadInput(f"expected a cell that can draw itself, got {type(cell).__name__}")
    timing = cell.snapshot(out, width, height)
    total = timing["render_ms"] + timing["write_ms"]
    checks = [upper("render + write time", total, SNAPSHOT_BUDGET_MS, "ms"),
              lower("PNG size", timing["bytes"], 1.0, "bytes")]
    return {"out": str(out), "width": width, "height": height, **timing,
            "checks": [_check_dict(c) for c in checks]}


def cell_status(cell: Cell) -> dict[str, Any]:
    """``status`` of every device and ``checks``: each hexapod's limit margin and the rail's
    end-stop clearance."""
    st = cell.status()
    checks = [lower(f"{n}: limit margin", h["min_margin"], 0.0, "m or rad")
              for n, h in st["hexapods"].items()]
    checks.append(rail_clearance(st))
    return {"status": st, "checks": [_check_dict(c) for c in checks]}


# ------------------------------------------------------------------ setting up
def set_up(workspace: Workspace, store: SkillStore, open_cell: Callable[[], Cell], *,
           save: Callable[[Persistable], object], overwrite: bool = False,
           wall: WallClock = time.perf_counter) -> dict[str, Any]:
    """Build the workspace's cell, install the example behaviours and teach their skills on it
    (``cell init``), and ``save(cell)`` its state.

    Returns
    -------
    dict
        ``build_ms`` (building the cell), ``checks`` (smallest hexapod limit margin, rail
        position in range), ``status`` and ``examples`` (written behaviours, taught skills).
    """
    t0 = wall()
    cell = open_cell()
    try:
        build_ms = 1000.0 * (wall() - t0)
        examples = install_examples(workspace, store, cell, overwrite=overwrite)
        st = cell.status()
        if isinstance(cell, Persistable):
            save(cell)
    finally:
        if isinstance(cell, Closeable):
            cell.close()
    checks = [lower("hexapod min margin", min(h["min_margin"] for h in st["hexapods"].values()),
                    0.0, "m or rad"),
              lower("rail position in range", st["rail"]["position"], 0.0, "m")]
    return {"build_ms": build_ms, "checks": [_check_dict(c) for c in checks], "status": st,
            "examples": examples}
