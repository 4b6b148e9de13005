"""Determinism across the part-model refactoring: a fixed scenario of the simulated cell,
through its public API only (rail push and back, table turn, hexapod reconfiguration X07 ->
X82, a braked rail dragged, a released plate lifted past its leg limits), reduced to numbers
and compared with ``parts_reference.json``, recorded with the same scenario on main before the
part models (commit cfea6f7, where ``CellCore`` held every part's state).

The same seed and the same calls give bit-identical results on one machine; the comparison
allows a relative 1e-9 so that another CPU's floating-point kernels do not fail it, which is
still far below what a changed constraint, motor or check order moves (1e-4 and more).
"""

from __future__ import annotations

import json
import math
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from engine.capabilities import MotionTelemetry
from engine.errors import DeviceError
from engine.ports import wait
from engine.programs import (
    approach,
    latch,
    move_linear,
    move_rail,
    reconfigure_hexapods,
    turn_table,
)
from sim.cell import make_sim_cell

REFERENCE = Path(__file__).with_name("parts_reference.json")


def _telemetry(tel: MotionTelemetry | None) -> dict[str, Any]:
    assert tel is not None
    out: dict[str, Any] = {"n": len(tel.t), "t_end": float(tel.t[-1]) if len(tel.t) else 0.0,
                           "tau_abs_sum": float(np.abs(tel.tau).sum()),
                           "tau_abs_max": np.abs(tel.tau).max(axis=0).tolist() if len(tel.t)
                           else [],
                           "rail_end": float(tel.rail[-1]) if len(tel.t) else 0.0,
                           "table_end": float(tel.table[-1]) if len(tel.t) else 0.0}
    out["legs"] = {n: [len(v), float(np.asarray(v).sum())] for n, v in sorted(tel.legs.items())}
    out["min_margin"] = {n: float(m) for n, m in sorted(tel.min_margin.items())}
    return out


def _state(cell: Any) -> dict[str, Any]:
    st = cell.sim_state()
    status = cell.status()
    return {"sim_state": st,
            "margins": {n: h["min_margin"] for n, h in sorted(status["hexapods"].items())},
            "legs": {n: h["leg_lengths"] for n, h in sorted(status["hexapods"].items())},
            "tau": status["arm"]["tau"], "mode": status["mode"]}


def _events(cell: Any) -> list[str]:
    counts = Counter(f"{e.device}:{e.kind}" for e in cell.drain_events())
    return sorted(f"{k} x{v}" for k, v in counts.items())


def _latch(cell: Any, name: str) -> None:
    comp = next(c for c in cell.components() if c.name == name)
    approach(cell, comp.coupling, 0.08, f"approach {name}")
    latch(cell, name)


def run_scenario(make_cell: Any) -> dict[str, Any]:
    """Run the scenario on ``make_cell(seed=0)`` and return its numbers (plain JSON types)."""
    out: dict[str, Any] = {}
    with make_cell(seed=0) as cell:
        cell.start_recording()
        assert move_rail(cell, 0.35).ok
        assert move_rail(cell, 0.55).ok
        out["rail"] = {"telemetry": _telemetry(cell.stop_recording()), **_state(cell),
                       "events": _events(cell)}
        cell.go_ready()
        cell.start_recording()
        assert turn_table(cell, 1).ok
        out["table"] = {"telemetry": _telemetry(cell.stop_recording()), **_state(cell),
                        "events": _events(cell)}
        cell.go_ready()
        cell.start_recording()
        assert reconfigure_hexapods(cell, cell.plan_hexapods("X82").plan).ok
        out["hexapods"] = {"telemetry": _telemetry(cell.stop_recording()), **_state(cell),
                           "events": _events(cell)}
        # a braked part dragged: the brakes engage while the arm still pushes the carriage
        cell.go_ready()
        _latch(cell, "rail_anchor")
        cell.rail.release_brakes()
        start = cell.arm.state().tool_pose
        goal = start.copy()
        goal[0] -= 0.1
        t = np.linspace(0.0, 2.0, 101)
        u = (t / 2.0)[:, None]
        motion = cell.arm.follow_cartesian_trajectory(
            t, start + (u ** 3 * (10 - 15 * u + 6 * u * u)) * (goal - start))
        cell.clock.sleep(0.5)
        cell.rail.engage_brakes()
        wait(motion, cell.clock, 1.0)
        out["drag"] = {"status": motion.status.value, "error": str(motion.error),
                       **_state(cell), "events": _events(cell)}
        cell.arm.reset_protective_stop()
        cell.tool_changer.unlock()
        # a released plate lifted past its leg limits
        cell.go_ready()
        _latch(cell, "H2")
        cell.hexapods["H2"].release_brakes()
        goal = cell.arm.state().tool_pose
        goal[2] += 0.2
        try:
            move_linear(cell, goal, "lift", speed=0.1)
            stopped = ""
        except DeviceError as exc:
            stopped = str(exc)
        out["legs"] = {"error": stopped, "pstop": cell.arm.state().protective_stop,
                       **_state(cell), "events": _events(cell)}
    return out


def _differences(a: Any, b: Any, where: str = "") -> list[str]:
    """Where two JSON trees differ (floats within a relative 1e-9, module docstring)."""
    if isinstance(a, dict) and isinstance(b, dict):
        if sorted(a) != sorted(b):
            return [f"{where}: keys {sorted(a)} != {sorted(b)}"]
        return [d for k in a for d in _differences(a[k], b[k], f"{where}.{k}")]
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{where}: length {len(a)} != {len(b)}"]
        return [d for i, (x, y) in enumerate(zip(a, b, strict=True))
                for d in _differences(x, y, f"{where}[{i}]")]
    if isinstance(a, float) or isinstance(b, float):
        ok = isinstance(a, int | float) and isinstance(b, int | float) and \
            math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)
        return [] if ok else [f"{where}: {a!r} != {b!r}"]
    return [] if a == b else [f"{where}: {a!r} != {b!r}"]


def test_the_scenario_ends_as_it_did_before_the_part_models() -> None:
    got = json.loads(json.dumps(run_scenario(make_sim_cell)))
    expected = json.loads(REFERENCE.read_text(encoding="utf-8"))
    assert _differences(got, expected) == []
    # the scenario did what it says
    assert got["rail"]["sim_state"]["rail"]["position"] == pytest.approx(0.55, abs=1e-3)
    assert got["table"]["sim_state"]["table"]["angle"] == pytest.approx(np.pi / 2, abs=1e-6)
    assert set(got["hexapods"]["telemetry"]["legs"]) == {"H1", "H2", "H3"}
    assert "drag" in got["drag"]["error"] and got["drag"]["status"] == "failed"
    assert got["legs"]["pstop"].startswith("H2: leg") and got["legs"]["margins"]["H2"] < 0.0


def test_the_comparison_sees_a_changed_number() -> None:
    tree = {"a": [1.0, {"b": 2.0}], "c": "x"}
    assert _differences(tree, json.loads(json.dumps(tree))) == []
    assert _differences(tree, {"a": [1.0, {"b": 2.0 + 1e-6}], "c": "x"}) == [
        f".a[1].b: 2.0 != {2.0 + 1e-6!r}"]
    assert _differences(tree, {"a": [1.0], "c": "x"}) == [".a: length 2 != 1"]
