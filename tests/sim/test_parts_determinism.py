"""Determinism across the part-model refactoring: a fixed scenario of the simulated cell,
through its public API only (rail push and back, table turn, hexapod reconfiguration X07 ->
X82, a braked rail dragged, a released plate lifted past its leg limits), reduced to numbers
and compared with ``parts_reference.json``, recorded with the same scenario on main before the
part models (commit cfea6f7, where ``CellCore`` held every part's state). Likewise states saved
by main (``sim_states_main.json``: ``sim_state.json`` files as a workspace keeps them) load
into the same cell and move on alike.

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
from engine.errors import DeviceError, InterlockError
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
SAVED_STATES = Path(__file__).with_name("sim_states_main.json")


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


def restored(state: dict[str, Any]) -> dict[str, Any]:
    """A fresh cell put into a saved ``state``: its status and state, and its state after a
    short motion when latched onto something that moves (plain JSON types)."""
    with make_sim_cell(seed=0, state=state) as cell:
        out = {"status": cell.status(), "sim_state": cell.sim_state()}
        if state["tool_changer"]["attached"] in ("H1", "gripper"):
            goal = cell.arm.state().tool_pose
            goal[2] -= 0.01
            move_linear(cell, goal, "continue", speed=0.05)
            out["after_motion"] = cell.sim_state()
        result: dict[str, Any] = json.loads(json.dumps(out))
        for key in ADDED_SINCE:                 # status keys the reference predates
            section, name = key.split(".")
            result["status"][section].pop(name, None)
        return result


#: Status keys added after the reference states were saved (issue 13's recovery: the arm's
#: ready and rest configurations, the rail's stations); configuration, not motion.
ADDED_SINCE = ("arm.ready_q", "arm.rest_q", "rail.stations")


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


def test_states_saved_before_the_part_models_load_and_move_on_alike() -> None:
    saved = json.loads(SAVED_STATES.read_text(encoding="utf-8"))
    assert set(saved["restored"]) == {"after_rail_push", "latched_braked_rail",
                                      "latched_braked_plate", "plate_released"}
    for name, expected in saved["restored"].items():
        assert _differences(restored(saved["states"][name]), expected) == [], name
    assert saved["restored"]["plate_released"]["status"]["mode"] == "dynamic"


def test_a_state_saved_with_a_tool_away_from_its_slot_loads() -> None:
    """Regression: restoring re-latched by alignment, but a sim_state keeps no tool pose, so a
    tool on the flange away from its rack slot was not found ("expected the tool changer
    latched onto gripper, got nothing") and the workspace's cell could not be built."""
    state = json.loads(SAVED_STATES.read_text(encoding="utf-8"))["states"]["gripper_mounted"]
    with make_sim_cell(seed=0, state=state) as cell:
        st = cell.status()
        assert st["tool_mounted"] == "gripper" and not st["tools"]["gripper"]["docked"]
        assert st["tool_changer"] == {"locked": True, "air": True, "attached": "gripper"}
        gripper = next(c for c in cell.components() if c.name == "gripper")
        np.testing.assert_allclose(gripper.coupling, cell.arm.state().tool_pose, atol=1e-12)
        np.testing.assert_array_equal(cell.arm.state().q, state["arm"]["q"])
        with pytest.raises(InterlockError, match="docked in its rack slot"):
            cell.tool_changer.unlock()
        assert _differences(cell.sim_state(), state) == []
