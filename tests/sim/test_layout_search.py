"""Layout search in simulation (3.2.2): search files, placed configs, the torque sum (3.24)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pybullet as p
import pytest
import yaml

from console.composition.search import EXAMPLE_SEARCH, evaluate_placement, run_search
from engine.errors import BadInput
from engine.parallel import LocalPool
from sim.cell.config import default_config_dict, parse_config
from sim.robot import RobotModel
from sim.robot.bullet import load_panda
from sim.search import (
    failure_kind,
    failure_legend,
    heat_map_png,
    heat_map_text,
    load_search,
    placed_config,
    search_from_dict,
    torque_sum,
    uniform_joint_trajectory,
)


@pytest.fixture(scope="module")
def model() -> RobotModel:
    return RobotModel("tool_changer")


@pytest.fixture(scope="module")
def client() -> Iterator[int]:
    cid = p.connect(p.DIRECT)
    p.setGravity(0.0, 0.0, -9.81, physicsClientId=cid)
    yield cid
    p.disconnect(physicsClientId=cid)


def test_example_search_parses_with_the_current_placement(tmp_path: Path) -> None:
    path = tmp_path / "search.yaml"
    path.write_text(EXAMPLE_SEARCH)
    spec = load_search(path)
    assert spec.sequence == "screw_side" and spec.component == "tool_rack"
    assert spec.xs == (-0.3, 0.0, 0.3) and spec.ys == (-0.1, 0.0, 0.1)
    assert len(spec.offsets) == 9 and (0.0, 0.0) in spec.offsets
    assert search_from_dict(spec.to_dict()) == spec
    only = search_from_dict({"sequence": "s", "component": "hexapods",
                             "placements": [[0.1, 0.0]]})
    assert only.offsets == ((0.1, 0.0), (0.0, 0.0))        # the current one is added
    for bad in ({"sequence": "s", "component": "robot"},
                {"sequence": "s", "component": "hexapods", "grid": {"x": {"from": 1, "to": 0,
                                                                         "step": 0.1}}},
                {"sequence": "s", "component": "hexapods", "oops": 1}):
        with pytest.raises(BadInput, match="search file"):
            search_from_dict(bad)


def test_placed_config_moves_only_the_component() -> None:
    base = parse_config(default_config_dict()).to_dict()
    moved = placed_config(base, "robot_base", (0.1, -0.05))
    assert moved["rail"]["position"] == pytest.approx(base["rail"]["position"] + 0.1)
    assert moved["rail"]["origin"][1] == pytest.approx(base["rail"]["origin"][1] - 0.05)
    assert moved["tools"] == base["tools"]
    t = placed_config(base, "trolley:trolley1", (0.0, 0.2))
    assert t["trolleys"][0]["pose"][1] == pytest.approx(base["trolleys"][0]["pose"][1] + 0.2)
    assert t["trolleys"][0]["parts"][0]["grasp"][1] == pytest.approx(
        base["trolleys"][0]["parts"][0]["grasp"][1] + 0.2)
    r = placed_config(base, "tool_rack", (0.03, 0.0))
    assert all(a["slot"][0] == pytest.approx(b["slot"][0] + 0.03)
               for a, b in zip(r["tools"], base["tools"], strict=True))
    h = placed_config(base, "hexapods", (-0.02, 0.01))
    assert h["hexapods"]["origin"][:2] == pytest.approx(
        [base["hexapods"]["origin"][0] - 0.02, base["hexapods"]["origin"][1] + 0.01])
    with pytest.raises(BadInput, match="no trolley"):
        placed_config(base, "trolley:nope", (0.0, 0.0))


def test_finite_differences_of_a_known_profile() -> None:
    t = np.linspace(0.0, 2.0, 401)
    q = np.stack([np.sin(2.0 * t), t ** 2], axis=1)
    tu, qu, qd, qdd = uniform_joint_trajectory(t, q, dt=0.005)
    inner = slice(2, -2)
    np.testing.assert_allclose(qd[inner, 0], 2.0 * np.cos(2.0 * tu[inner]), atol=2e-3)
    np.testing.assert_allclose(qdd[inner, 1], 2.0, atol=2e-3)


def test_torque_sum_matches_pybullet_inverse_dynamics(model: RobotModel, client: int) -> None:
    """(3.24) on a known trajectory: joints 2 and 4 swing with analytic qd, qdd; the torques
    of (3.25) without friction from PyBullet's RNEA on the same URDF, summed independently."""
    robot = load_panda(client)
    dt = 0.002
    t = np.arange(0.0, 1.0 + 1e-9, dt)
    home = np.array([0.0, -0.5, 0.0, -2.2, 0.0, 1.7, 0.785])
    a, w = np.array([0.0, 0.4, 0.0, 0.3, 0.0, 0.0, 0.0]), 2.0 * np.pi
    q = home + np.sin(w * t)[:, None] * a
    qd = w * np.cos(w * t)[:, None] * a
    qdd = -w * w * np.sin(w * t)[:, None] * a
    tau = np.stack([robot.inverse_dynamics(q[k], qd[k], qdd[k]) for k in range(t.size)])
    expected = float(np.sum(np.sqrt(np.sum(tau ** 2, axis=1))))
    got = torque_sum(model, t, q, dt=dt, friction=False)
    assert got["samples"] == t.size
    assert got["torque_sum"] == pytest.approx(expected, rel=2e-3)
    # static: only gravity g(q) -- the norm of the gravity torques, times T
    still = torque_sum(model, t[:50], np.repeat(home[None], 50, axis=0), dt=dt, friction=False)
    g = robot.inverse_dynamics(home, np.zeros(7), np.zeros(7))
    assert still["torque_sum"] == pytest.approx(50 * np.linalg.norm(g), rel=1e-6)
    # friction f_fric(qd) of (3.25) changes the torques while moving, not at rest
    assert torque_sum(model, t, q, dt=dt)["torque_sum"] != pytest.approx(got["torque_sum"],
                                                                          rel=1e-4)
    assert torque_sum(model, t[:50], np.repeat(home[None], 50, axis=0), dt=dt)[
        "torque_sum"] == pytest.approx(still["torque_sum"], rel=1e-9)


def test_failure_kinds_from_device_reasons() -> None:
    assert failure_kind("pick_screwdriver: pick_tool: step 2 'approach screwdriver': arm: the "
                        "Cartesian path leaves the arm's reach at [-0.15, -0.391, 1.048] m") \
        == "unreachable"
    assert failure_kind("place_screwdriver: arm: joint 5 would move at 3.226 rad/s between "
                        "samples 90 and 91, above its limit 2.610 rad/s") == "joint speed"
    assert failure_kind("home: arm: sample 3 puts joint 4 at -3.1 rad, outside [-3.07, -0.07] "
                        "rad") == "joint range"
    assert failure_kind("pick_tool: InterlockError: the tool changer holds 'x'") == "interlock"
    assert failure_kind("config: BadInput: rail.position 1.2 outside [0, 1]") == "config"
    assert failure_kind("task: worker died") == "worker died"
    assert failure_kind("something else") == "failed"
    doc = {"rows": [{"ok": False, "offset": [0.1, 0.0], "reason": "a: the arm's reach"},
                    {"ok": True, "offset": [0.0, 0.0], "reason": ""},
                    {"ok": False, "offset": [0.2, 0.0], "reason": "b: out of reach"},
                    {"ok": False, "offset": [0.3, 0.0], "reason": "c: 3 rad/s above its limit"}]}
    legend = failure_legend(doc)
    assert legend[0].startswith("unreachable (2x, e.g. at (+0.10, +0.00) m): a: the arm's")
    assert legend[1].startswith("joint speed (1x")
    assert len(failure_legend(doc, width=20)[0]) == 20


def test_a_config_out_of_range_is_a_result_with_its_reason() -> None:
    spec = search_from_dict({"sequence": "reposition_rail", "component": "robot_base",
                             "grid": {"x": [-0.6]}})       # the carriage off the rail
    row = evaluate_placement({"spec": spec.to_dict(), "offset": [-0.6, 0.0], "index": 0})
    assert not row["ok"] and row["failure"] == "config"
    assert row["reason"].startswith("config:") and "rail.position" in row["reason"]


def _row(doc: dict, dx: float, dy: float) -> dict:
    return next(r for r in doc["rows"] if r["offset"] == pytest.approx([dx, dy]))


def test_example_search_end_to_end_placement_matters(tmp_path: Path) -> None:
    """The shipped 3 x 3 example (tool rack moved while a screw is fastened, Fig. 3.5): the
    metrics change with the placement along both axes, the placement the arm cannot serve is
    a failed result with its reason, and the best placement beats the current one."""
    spec = search_from_dict(yaml.safe_load(EXAMPLE_SEARCH))
    with LocalPool(2) as pool:
        doc = run_search(spec, pool=pool)
    rows = doc["rows"]
    assert len(rows) == 9 and doc["succeeded"] == 8
    bad = _row(doc, -0.3, -0.1)                            # rack far from the robot, to -y
    assert not bad["ok"] and bad["failure"] == "unreachable"
    assert bad["reason"].startswith("pick_screwdriver:") and "reach" in bad["reason"]
    ok = [r for r in rows if r["ok"]]
    assert all(r["cycle_time"] > 30.0 and r["torque_sum"] > 0 and r["cpu"] > 0 for r in ok)
    times = [r["cycle_time"] for r in ok]
    sums = [r["torque_sum"] for r in ok]
    assert max(times) - min(times) > 5.0                   # seconds of cycle time
    assert max(sums) > 1.3 * min(sums)
    # along x (rack toward the robot's base): shorter moves, shorter cycle, fewer torques
    line = [_row(doc, dx, 0.0) for dx in (-0.3, 0.0, 0.3)]
    assert line[0]["cycle_time"] > line[1]["cycle_time"] + 2 > line[2]["cycle_time"] + 4
    assert line[0]["torque_sum"] > line[1]["torque_sum"] > line[2]["torque_sum"]
    # along y the torque sum changes markedly although the cycle time hardly does (Fig. 3.5b)
    col = [_row(doc, 0.0, dy) for dy in (-0.1, 0.0, 0.1)]
    assert col[0]["torque_sum"] > 1.1 * col[1]["torque_sum"] > 1.2 * col[2]["torque_sum"]
    best, imp = doc["best"], doc["improvement"]
    assert doc["current"]["offset"] == [0.0, 0.0] and best["offset"] == pytest.approx([0.3, 0.1])
    assert imp["cycle_time"] > 5.0 and imp["cycle_time_percent"] > 10.0
    assert imp["torque_sum"] > 0.2 * doc["current"]["torque_sum"]
    png = heat_map_png(doc, tmp_path / "hm.png")
    assert png.stat().st_size > 5000
    text = heat_map_text(doc)                              # top row = largest y
    assert text[2][0] == ("x reach", "red") and text[0][0][1] != "red"
    assert text[1][1][0] == f"{doc['current']['cycle_time']:.4g}"
