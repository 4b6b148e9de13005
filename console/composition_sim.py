"""Composition root of ``cell init`` and ``cell sim``: the only console module that imports
:mod:`sim.cell`.

Each ``cell sim ...`` command is a fresh process, so the mechanical state of the simulated cell
(rail position, table angle, hexapod plates, arm, tool changer, tools) lives in the workspace:
``<home>/sim_state.json`` is read at start and rewritten atomically after every command (also
after a failed one: the cell is then in its safe state). Calibrated frames persist in
``<home>/frames.json``. The reconfiguration commands run the programs of
:mod:`engine.programs` (written against the ports) on the simulated cell.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from engine.behaviours.examples import install_examples
from engine.errors import BadInput, DeviceError
from engine.programs import ProgramReport, move_rail, reconfigure_hexapods, turn_table
from engine.remote import hold_cell
from engine.store import SkillStore
from engine.workspace import Workspace, open_workspace
from sim.cell import SimCell, load_config, make_sim_cell
from sim.cell.config import config_yaml
from sim.cell.devices.frames import write_json_atomic
from sim.cell.plots import plot_leg_lengths, plot_torques
from sim.conventions import pose7_from_transform, transform_from_pose7
from sim.layout.paths import plan_reconfiguration
from sim.layout.solution import load_solution
from sim.robot.errors import IKError

CELL_FILE = "cell.yaml"
STATE_FILE = "sim_state.json"
FRAMES_FILE = "frames.json"
#: Snapshot time budget (issue 5) [ms].
SNAPSHOT_BUDGET_MS = 100.0
#: How far the bases of a given solution may be from the installed ones [m].
BASE_TOLERANCE = 1e-3


@dataclass
class Check:
    """A check a command made: value against limit; margin >= 0 passes."""

    name: str
    value: float
    limit: float
    margin: float
    unit: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "value": self.value, "limit": self.limit,
                "margin": self.margin, "unit": self.unit, "ok": self.margin >= 0.0}


def upper(name: str, value: float, limit: float, unit: str = "") -> Check:
    """A check ``value <= limit``."""
    return Check(name, float(value), float(limit), float(limit) - float(value), unit)


def lower(name: str, value: float, limit: float, unit: str = "") -> Check:
    """A check ``value >= limit``."""
    return Check(name, float(value), float(limit), float(value) - float(limit), unit)


# ------------------------------------------------------------------ workspace
def init_workspace(home: str | None, force: bool = False) -> dict[str, Any]:
    """Write the default ``cell.yaml`` (kept when it exists, unless ``force``) and reset the
    simulation state; returns what was written and the checks made."""
    ws = open_workspace(home)
    path = ws.root / CELL_FILE
    wrote = False
    if force or not path.exists():
        tmp = path.with_suffix(".yaml.tmp")
        tmp.write_text(config_yaml(), encoding="utf-8")
        tmp.replace(path)
        wrote = True
    (ws.root / STATE_FILE).unlink(missing_ok=True)
    t0 = time.perf_counter()
    with open_cell(ws) as cell:
        build_ms = 1000.0 * (time.perf_counter() - t0)
        examples = install_examples(ws, SkillStore(ws.store_dir), cell,
                                    plans=example_plans(cell), overwrite=force)
        st = cell.status()
        save_state(cell, ws)
    checks = [lower("hexapod min margin", min(h["min_margin"] for h in st["hexapods"].values()),
                    0.0, "m or rad"),
              lower("rail position in range", st["rail"]["position"], 0.0, "m")]
    return {"home": str(ws.root), "cell_yaml": str(path), "written": wrote,
            "state": str(ws.root / STATE_FILE), "build_ms": build_ms,
            "checks": [c.to_dict() for c in checks], "status": st, "examples": examples}


def example_plans(cell: SimCell) -> dict[str, Any] | None:
    """Hexapod plans X07 <-> X82 of the installed layout (world frame) for the example
    behaviours (:func:`engine.behaviours.examples.install_examples`); None when the layout has
    no such workpieces (the examples then plan small synthetic moves)."""
    sc = cell.core.scene
    plans = []
    for a, b in (("X07", "X82"), ("X82", "X07")):
        try:
            rp = plan_reconfiguration(sc.problem, sc.solution, a, b)
        except ValueError:
            return None
        doc = rp.to_dict()
        for hp, out in zip(rp.hexapods, doc["hexapods"], strict=True):
            if hp.chosen is not None:
                layout2world = sc.layout2world
                out["poses_world"] = [
                    pose7_from_transform(layout2world @ transform_from_pose7(p)).tolist()
                    for p in hp.poses_world()]
        plans.append(doc)
    return {"plans": plans}


def open_cell(ws: Workspace, owner: str = "a cell command") -> SimCell:
    """The simulated cell of the workspace, in its persisted state.

    The calling process becomes the owner of the workspace's cell until the cell is closed
    (:func:`engine.remote.hold_cell`): a second process that tries — another command, or a
    cell server — gets :class:`~engine.errors.CellBusy` naming ``owner``, instead of moving a
    second copy of the cell and overwriting the saved state.
    """
    path = ws.root / CELL_FILE
    if not path.exists():
        raise BadInput(f"no {CELL_FILE} in {ws.root}; run 'cell init --home {ws.root}' first")
    lock = hold_cell(ws.root, owner)
    try:
        cell = _build_cell(ws, path)
    except BaseException:
        lock.release()
        raise
    cell.on_close(lock.release)
    return cell


def _build_cell(ws: Workspace, path: Path) -> SimCell:
    cfg = load_config(path)
    state = None
    state_path = ws.root / STATE_FILE
    if state_path.exists():
        try:
            state = json.loads(state_path.read_text(encoding="utf-8"))
        except ValueError as exc:
            raise BadInput(f"{state_path}: not JSON ({exc}); delete it to start from "
                           f"{CELL_FILE}") from None
    return make_sim_cell(cfg, seed=0, state=state, frames_path=ws.root / FRAMES_FILE)


def workspace(home: str | None) -> Workspace:
    """The resolved workspace."""
    return open_workspace(home)


def save_state(cell: SimCell, ws: Workspace) -> Path:
    """Write ``sim_state.json`` atomically."""
    path = ws.root / STATE_FILE
    write_json_atomic(path, cell.sim_state())
    return path


# ------------------------------------------------------------------ commands
def go_ready(cell: SimCell) -> float:
    """Move the arm to its ready configuration before a program (see :meth:`SimCell.go_ready`),
    unless it is latched or stopped (then the program refuses with its own message)."""
    if cell.arm.state().protective_stop or cell.tool_changer.state().attached:
        return 0.0
    return cell.go_ready()


def _result(cell: SimCell, report: ProgramReport | None, checks: list[Check], wall: float,
            sim_time: float, extra: dict[str, Any]) -> dict[str, Any]:
    checks = list(checks)
    if report is not None:
        checks = [Check(c.name, c.value, c.limit, c.margin, c.unit) for c in report.checks] \
            + checks
    return {"report": None if report is None else report.to_dict(),
            "checks": [c.to_dict() for c in checks], "sim_seconds": sim_time,
            "wall_seconds": wall, "real_time_factor": sim_time / wall if wall > 0 else None,
            "status": cell.status(), **extra}


def _torque_checks(cell: SimCell) -> list[Check]:
    tel = cell.core.telemetry
    if tel is None or not tel.tau:
        return []
    tau = np.abs(np.asarray(tel.tau)).max(axis=0)
    ratio = tau / cell.core.effort
    k = int(np.argmax(ratio))
    return [upper(f"peak joint torque (joint {k + 1}) during dynamics", float(tau[k]),
                  float(cell.core.effort[k]), "N m")]


def sim_rail(cell: SimCell, position: float, plot: Path | None) -> dict[str, Any]:
    """Push the base along the rail to ``position`` (engine.programs.move_rail)."""
    t0, s0 = time.perf_counter(), cell.clock.now()
    cell.record(True)
    try:
        go_ready(cell)
        report = move_rail(cell, position)
    finally:
        wall, sim_time = time.perf_counter() - t0, cell.clock.now() - s0
        checks = _torque_checks(cell)
        tel = cell.record(False)
        if plot is not None and tel is not None and tel.t:
            plot_torques(tel, cell.core.effort, plot)
    rng = cell.status()["rail"]["range"]
    pos = cell.rail.state().position
    checks.append(lower("rail end-stop clearance", min(pos - rng[0], rng[1] - pos), 0.0, "m"))
    return _result(cell, report, checks, wall, sim_time,
                   {"plot": None if plot is None else str(plot)})


def reach_check(cell: SimCell, what: str, poses: list[Any]) -> Check:
    """How many of the tool-frame targets (4, 4) the arm cannot reach from where its base is
    (IK with restarts); raises a DeviceError naming the rail position when any."""
    core = cell.core
    missed = 0
    for T in poses:
        try:
            core.ik(T, core.model.home)
        except IKError:
            missed += 1
    check = upper(f"{what}: targets out of reach", missed, 0, "")
    if missed:
        raise DeviceError(f"{what}: {missed} of {len(poses)} target(s) are out of the arm's "
                          f"reach from rail position {cell.rail.state().position:.3f} m; "
                          f"move the rail first (cell sim rail --to X)", device="arm")
    return check


def sim_table(cell: SimCell, index: int) -> dict[str, Any]:
    """Turn the table to ``index`` (engine.programs.turn_table)."""
    core = cell.core
    checks = []
    if 0 <= index < len(core.indices):
        angles = np.linspace(core.table_angle(), core.indices[index], 7)
        checks.append(reach_check(cell, "table handle along the turn",
                                  list(core.rotate_handle_path(angles))))
    t0, s0 = time.perf_counter(), cell.clock.now()
    cell.record(True)
    try:
        go_ready(cell)
        report = turn_table(cell, index)
    finally:
        wall, sim_time = time.perf_counter() - t0, cell.clock.now() - s0
        checks += _torque_checks(cell)
        cell.record(False)
    return _result(cell, report, checks, wall, sim_time, {})


def hexapod_plan(cell: SimCell, solution_path: Path | None, workpiece: str
                 ) -> tuple[dict[str, tuple[Any, Any]], list[Check], dict[str, Any]]:
    """Top-plate trajectories (world) from the current workpiece to ``workpiece`` (3.23)."""
    sc = cell.core.scene
    solution = sc.solution if solution_path is None else load_solution(solution_path)
    if solution.hexapod_names != sc.solution.hexapod_names:
        raise BadInput(f"{solution_path}: hexapods {solution.hexapod_names} differ from the "
                       f"installed ones {sc.solution.hexapod_names}")
    offset = float(np.max(np.abs(np.asarray(solution.bases)[:, :3]
                                 - np.asarray(sc.solution.bases)[:, :3])))
    checks = [upper("solution bases vs installed bases", offset, BASE_TOLERANCE, "m")]
    if offset > BASE_TOLERANCE:
        raise BadInput(f"{solution_path}: its hexapod bases are up to {offset * 1000:.1f} mm "
                       f"from the installed ones; install the hexapods of this layout first "
                       f"(hexapods.solution in cell.yaml)")
    if workpiece not in solution.workpiece_names:
        raise BadInput(f"workpiece {workpiece!r} is not in the solution; it has "
                       f"{solution.workpiece_names}")
    current = cell.core.workpiece
    plan: dict[str, tuple[Any, Any]] = {}
    info: dict[str, Any] = {"from": current, "to": workpiece}
    if current == workpiece:
        return plan, checks, info
    rp = plan_reconfiguration(sc.problem, solution, current, workpiece)
    info["routes"] = {hp.hexapod: None if hp.chosen is None else hp.chosen.name
                      for hp in rp.hexapods}
    if rp.status != "ok":
        raise BadInput(f"no valid reconfiguration path {current} -> {workpiece}: {rp.reason}")
    for hp in rp.hexapods:
        if hp.chosen is None:
            raise BadInput(f"{hp.hexapod}: no valid reconfiguration route")
        poses = np.array([pose7_from_transform(sc.layout2world @ transform_from_pose7(p))
                          for p in hp.poses_world()])
        plan[hp.hexapod] = (hp.chosen.times, poses)
        checks.append(lower(f"{hp.hexapod}: planned path margin",
                            min(hp.chosen.margins.values()), 0.0, "m or rad"))
    return plan, checks, info


def sim_hexapods(cell: SimCell, solution_path: Path | None, workpiece: str,
                 plot: Path | None) -> dict[str, Any]:
    """Reconfigure every hexapod to ``workpiece`` (engine.programs.reconfigure_hexapods)."""
    plan, checks, info = hexapod_plan(cell, solution_path, workpiece)
    if plan:
        core = cell.core
        targets = []
        for name, (_, poses) in plan.items():
            c2p = core.hexapods[name].bodies.coupling2plate
            targets += [transform_from_pose7(poses[k]) @ c2p for k in (0, len(poses) // 2, -1)]
        checks.append(reach_check(cell, "hexapod couplings along the plan", targets))
    t0, s0 = time.perf_counter(), cell.clock.now()
    report = None
    if plan:
        cell.record(True)
        try:
            go_ready(cell)
            report = reconfigure_hexapods(cell, plan)
        finally:
            wall, sim_time = time.perf_counter() - t0, cell.clock.now() - s0
            checks += _torque_checks(cell)
            tel = cell.record(False)
            if tel is not None:
                for name, m in sorted(tel.min_margin.items()):
                    checks.append(lower(f"{name}: smallest limit margin measured every step",
                                        m, 0.0, "m or rad"))
            if plot is not None and tel is not None and tel.legs:
                limits = {h.bodies.name: tuple(h.bodies.geometry.leg_length)
                          for h in cell.core.hexapods.values()}
                plot_leg_lengths(tel, limits, plot)  # type: ignore[arg-type]
        cell.core.workpiece = workpiece
        cell.core.place_housings()
    else:
        wall, sim_time = time.perf_counter() - t0, 0.0
    return _result(cell, report, checks, wall, sim_time,
                   {**info, "plot": None if plot is None or not plan else str(plot)})


def sim_snapshot(cell: SimCell, out: Path, width: int, height: int) -> dict[str, Any]:
    """Render the cell to ``out`` (PNG)."""
    timing = cell.snapshot(out, width, height)
    total = timing["render_ms"] + timing["write_ms"]
    checks = [upper("render + write time", total, SNAPSHOT_BUDGET_MS, "ms"),
              lower("PNG size", timing["bytes"], 1.0, "bytes")]
    return {"out": str(out), "width": width, "height": height, **timing,
            "checks": [c.to_dict() for c in checks]}


def sim_status(cell: SimCell) -> dict[str, Any]:
    """Status of every device and the checks of the current state."""
    st = cell.status()
    checks = [lower(f"{n}: limit margin", h["min_margin"], 0.0, "m or rad")
              for n, h in st["hexapods"].items()]
    rng = st["rail"]["range"]
    pos = st["rail"]["position"]
    checks.append(lower("rail end-stop clearance", min(pos - rng[0], rng[1] - pos), 0.0, "m"))
    return {"status": st, "checks": [c.to_dict() for c in checks]}
