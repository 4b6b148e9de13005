"""Simulated-cell benchmark (issue 5): real-time factor of the simulation while motions run.

    .venv/bin/python bench/bench_sim.py            # table + step-size study
    .venv/bin/python bench/bench_sim.py --quick --json out.json

Real-time factor (RTF) = simulated seconds / wall seconds, measured around ``wait()`` on the
cell clock with the engine's default tick of 10 ms (each ``clock.sleep`` advances the physics),
"exec" excluding and "plan+exec" including the IK of the Cartesian path. Scenarios:

* free-space motion: a Cartesian line and a joint PTP with nothing passive coupled
  (kinematic playback), and the same with the fast path off (``physics.kinematic_free_space:
  false``: full dynamics), to show what the fast path buys;
* rail push: latched to the anchor, brakes released, the base pushed 0.2 m (full dynamics);
* table turn: latched to the handle, plungers retracted, 90 deg (full dynamics);
* hexapod carry: H1's via-T0 path X07 -> X82 (full dynamics, leg limits checked every step);
* sequence: ``move_rail`` + ``turn_table`` + ``reconfigure_hexapods`` of :mod:`engine.programs`
  back to back (approaches, latching, withdrawals included);
* snapshot: TinyRenderer 320 x 240 + PNG writing (median of 10).

Goals: RTF >= 50 for every scenario and the sequence; snapshot <= 100 ms.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from engine.ports import MotionStatus, wait  # noqa: E402
from engine.programs import (  # noqa: E402
    approach,
    latch,
    move_rail,
    reconfigure_hexapods,
    turn_table,
    withdraw,
)
from sim.cell import SimCell, make_sim_cell  # noqa: E402
from sim.conventions import pose7_from_transform, transform_from_pose7  # noqa: E402
from sim.robot.params import panda_params  # noqa: E402
from skills.ptp import minimum_jerk_pose  # noqa: E402

RTF_GOAL = 50.0
SNAPSHOT_GOAL_MS = 100.0


def _line(cell: SimCell, goal: np.ndarray, duration: float) -> tuple[np.ndarray, np.ndarray]:
    t = np.linspace(0.0, duration, int(duration / 0.02) + 1)
    start = cell.arm.state().tool_pose
    return t, minimum_jerk_pose(start, goal, duration, t).pose


def _timed(cell: SimCell, t: np.ndarray, poses: np.ndarray | None = None,
           q: np.ndarray | None = None) -> dict[str, float]:
    w0 = time.perf_counter()
    if poses is not None:
        motion = cell.arm.follow_cartesian_trajectory(t, poses)
    elif q is not None:
        motion = cell.arm.follow_joint_trajectory(t, q)
    else:
        raise ValueError("Expected poses or q")
    w1 = time.perf_counter()
    s0 = cell.clock.now()
    status = wait(motion, cell.clock, float(t[-1]) + 5.0)
    w2 = time.perf_counter()
    if status is not MotionStatus.SUCCEEDED:
        raise RuntimeError(f"benchmark motion ended {status}: {motion.error}")
    sim = cell.clock.now() - s0
    return {"sim_s": sim, "plan_ms": 1000 * (w1 - w0), "exec_rtf": sim / (w2 - w1),
            "total_rtf": sim / (w2 - w0)}


def _latch(cell: SimCell, kind: str, name: str = "") -> None:
    comp = next(c for c in cell.components() if c.kind == kind and (not name or c.name == name))
    approach(cell, comp.coupling, 0.08, "approach")
    latch(cell, comp.name)


def free_space(cell: SimCell) -> dict[str, Any]:
    goal = cell.arm.state().tool_pose
    goal[:3] += [-0.1, -0.15, -0.2]
    t, poses = _line(cell, goal, 3.0)
    line = _timed(cell, t, poses)
    q0 = cell.arm.state().q
    q1 = cell.ready_configuration
    tt = np.linspace(0.0, 3.0, 151)
    u = (tt / 3.0)[:, None]
    joint = _timed(cell, tt, q=q0 + u ** 3 * (10 - 15 * u + 6 * u * u) * (q1 - q0))
    return {"cartesian": line, "joint": joint}


def rail_push(cell: SimCell) -> dict[str, Any]:
    cell.go_ready()
    _latch(cell, "rail_anchor")
    cell.rail.release_brakes()
    anchor = cell.arm.state().tool_pose
    goal = anchor.copy()
    goal[0] += 0.2                      # flange -> +x relative to the base: base 0.2 m to -x
    t, poses = _line(cell, goal, 3.0)
    tel = cell.record(True)
    steps0 = cell.physics_steps
    r = _timed(cell, t, poses)
    r["position_after_push"] = cell.rail.state().position
    t, poses = _line(cell, cell.arm.state().tool_pose - (goal - anchor), 3.0)
    back = _timed(cell, t, poses)         # and back again
    cell.record(False)
    if tel is None:
        raise RuntimeError("no telemetry recorded")
    for k in ("sim_s", "plan_ms"):
        r[k] += back[k]
    r["exec_rtf"] = 2.0 / (1.0 / r["exec_rtf"] + 1.0 / back["exec_rtf"])
    r["total_rtf"] = 2.0 / (1.0 / r["total_rtf"] + 1.0 / back["total_rtf"])
    r["steps"] = cell.physics_steps - steps0
    r["peak_tau_ratio"] = float(np.max(np.abs(np.asarray(tel.tau)) / panda_params().effort))
    cell.rail.engage_brakes()
    cell.tool_changer.unlock()
    withdraw(cell, 0.08)
    return r


def table_turn(cell: SimCell) -> dict[str, Any]:
    cell.go_ready()
    _latch(cell, "table_handle")
    cell.table.retract_plungers()
    a0 = cell.table.state().angle
    n = 151
    u = np.linspace(0.0, 1.0, n)
    angles = a0 + (np.pi / 2) * u ** 3 * (10 - 15 * u + 6 * u * u)
    poses = np.array([pose7_from_transform(T) for T in cell.parts.table.handle_path(angles)])
    poses[0] = cell.arm.state().tool_pose
    r = _timed(cell, 3.0 * u, poses)
    cell.table.engage_plungers()
    cell.tool_changer.unlock()
    withdraw(cell, 0.08)
    return r


def _hexapod_plan(cell: SimCell, goal: str) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    return dict(cell.plan_hexapods(goal).plan)


def hexapod_carry(cell: SimCell) -> dict[str, Any]:
    cell.go_ready()
    t, top = _hexapod_plan(cell, "X82")["H1"]
    _latch(cell, "hexapod", "H1")
    cell.hexapods["H1"].release_brakes()
    h1 = cell.parts.hexapods["H1"]
    c2p = h1.coupling2plate
    poses = np.array([pose7_from_transform(transform_from_pose7(p) @ c2p) for p in top])
    poses[0] = cell.arm.state().tool_pose
    checks0 = h1.n_full_checks
    r = _timed(cell, t, poses)
    r["full_leg_checks"] = h1.n_full_checks - checks0
    r["steps"] = int(round(r["sim_s"] / cell.config.physics.time_step))
    cell.hexapods["H1"].engage_brakes()
    cell.tool_changer.unlock()
    withdraw(cell, 0.08)
    return r


def sequence(cell: SimCell) -> dict[str, Any]:
    s0, w0 = cell.clock.now(), time.perf_counter()
    cell.go_ready()
    move_rail(cell, 0.4)
    cell.go_ready()
    move_rail(cell, 0.55)
    cell.go_ready()
    turn_table(cell, 1)
    cell.go_ready()
    reconfigure_hexapods(cell, _hexapod_plan(cell, "X82"))
    sim, wall = cell.clock.now() - s0, time.perf_counter() - w0
    return {"sim_s": sim, "wall_s": wall, "total_rtf": sim / wall,
            "dynamic_steps": cell.physics_steps}


def snapshot(cell: SimCell, n: int) -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "cell.png"
        cell.snapshot(out)
        times = []
        for _ in range(n):
            t0 = time.perf_counter()
            cell.snapshot(out)
            times.append(1000 * (time.perf_counter() - t0))
        size = out.stat().st_size
    return {"median_ms": statistics.median(times), "max_ms": max(times), "bytes": size}


def step_study() -> list[dict[str, Any]]:
    """Rail push of 0.2 m at two time steps: accuracy and speed (the choice of h)."""
    rows = []
    for h, it in ((0.005, 20), (0.01, 20), (0.01, 10)):
        with make_sim_cell({"physics": {"time_step": h, "solver_iterations": it}}) as cell:
            start = cell.rail.state().position
            r = rail_push(cell)
            rows.append({"time_step": h, "solver_iterations": it, "exec_rtf": r["exec_rtf"],
                         "rail_error_mm": 1000 * abs(r["position_after_push"] - start + 0.2),
                         "peak_tau_ratio": r["peak_tau_ratio"]})
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="skip the step-size study")
    parser.add_argument("--no-fail", action="store_true", help="always exit 0")
    parser.add_argument("--json", type=Path, default=None, help="write the results here")
    args = parser.parse_args(argv)
    res: dict[str, Any] = {"python": platform.python_version(), "machine": platform.machine(),
                           "cpus": os.cpu_count(), "quick": args.quick}
    with make_sim_cell(seed=0) as cell:
        ph = cell.config.physics
        res["physics"] = {"time_step": ph.time_step, "solver_iterations": ph.solver_iterations}
        res["free_space"] = free_space(cell)
        res["rail_push"] = rail_push(cell)
        res["table_turn"] = table_turn(cell)
        res["hexapod_carry"] = hexapod_carry(cell)
        res["snapshot"] = snapshot(cell, 10)
    with make_sim_cell({"physics": {"kinematic_free_space": False}}, seed=0) as cell:
        res["free_space_dynamic"] = free_space(cell)
    with make_sim_cell(seed=0) as cell:
        res["sequence"] = sequence(cell)
    if not args.quick:
        res["step_study"] = step_study()

    print(f"Simulated cell: PyBullet DIRECT, time step {ph.time_step * 1000:.0f} ms, "
          f"{ph.solver_iterations} solver iterations, {os.cpu_count()} CPUs")
    print(f"{'scenario':<32} {'mode':<10} {'sim s':>7} {'plan ms':>8} {'RTF exec':>9} "
          f"{'RTF plan+exec':>14}")
    rows = [("free-space Cartesian line", "kinematic", res["free_space"]["cartesian"]),
            ("free-space joint PTP", "kinematic", res["free_space"]["joint"]),
            ("free-space line, no fast path", "dynamic", res["free_space_dynamic"]["cartesian"]),
            ("free-space PTP, no fast path", "dynamic", res["free_space_dynamic"]["joint"]),
            ("rail push 0.2 m and back", "dynamic", res["rail_push"]),
            ("table turn 90 deg", "dynamic", res["table_turn"]),
            ("hexapod carry H1", "dynamic", res["hexapod_carry"])]
    for name, mode, r in rows:
        print(f"{name:<32} {mode:<10} {r['sim_s']:7.2f} {r['plan_ms']:8.1f} "
              f"{r['exec_rtf']:9.0f} {r['total_rtf']:14.0f}")
    sq = res["sequence"]
    print(f"{'sequence (rail, table, hex)':<32} {'both':<10} {sq['sim_s']:7.2f} {'':>8} "
          f"{'':>9} {sq['total_rtf']:14.0f}")
    sn = res["snapshot"]
    print(f"snapshot 320x240: median {sn['median_ms']:.1f} ms, max {sn['max_ms']:.1f} ms, "
          f"{sn['bytes']} bytes")
    print(f"rail push peak |tau|/limit {res['rail_push']['peak_tau_ratio']:.2f}; hexapod carry "
          f"{res['hexapod_carry']['steps']} steps, {res['hexapod_carry']['full_leg_checks']} "
          f"full leg evaluations")
    if "step_study" in res:
        print("time-step study (rail push 0.2 m):")
        for r in res["step_study"]:
            print(f"  h = {r['time_step'] * 1000:4.1f} ms, {r['solver_iterations']:2d} it: RTF "
                  f"{r['exec_rtf']:5.0f}, rail error {r['rail_error_mm']:.2f} mm, peak "
                  f"|tau|/limit {r['peak_tau_ratio']:.3f}")
    goals = [(f"{name} RTF (plan+exec) >= {RTF_GOAL:.0f}", r["total_rtf"] >= RTF_GOAL)
             for name, _, r in rows if "no fast path" not in name]
    goals.append((f"sequence RTF >= {RTF_GOAL:.0f}", sq["total_rtf"] >= RTF_GOAL))
    goals.append((f"snapshot <= {SNAPSHOT_GOAL_MS:.0f} ms", sn["median_ms"] <= SNAPSHOT_GOAL_MS))
    print("Goals:")
    for text, ok in goals:
        print(f"  {'PASS' if ok else 'FAIL'}  {text}")
    res["goals"] = [{"goal": g, "status": "PASS" if ok else "FAIL"} for g, ok in goals]
    if args.json is not None:
        args.json.write_text(json.dumps(res, indent=1))
    failed = [g for g, ok in goals if not ok]
    return 0 if not failed or args.no_fail else 1


if __name__ == "__main__":
    sys.exit(main())
