"""Layout search in simulation (3.2.2): search files, placed configs, the torque sum (3.24)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pybullet as p
import pytest
import yaml

from console.composition_search import EXAMPLE_SEARCH, run_search
from engine.errors import BadInput
from engine.parallel import LocalPool
from sim.cell.config import default_config_dict, parse_config
from sim.robot import RobotModel
from sim.robot.bullet import load_panda
from sim.search import (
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
    assert spec.sequence == "reposition_rail" and spec.component == "robot_base"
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


def test_small_search_end_to_end(tmp_path: Path) -> None:
    d = yaml.safe_load(EXAMPLE_SEARCH)
    d["grid"] = {"x": [-0.6, -0.3, 0.0]}                  # -0.6: carriage off the rail
    d["parameters"] = {"dwell": 0.2}
    spec = search_from_dict(d)
    with LocalPool(2) as pool:
        doc = run_search(spec, pool=pool)
    rows = doc["rows"]
    assert [r["ok"] for r in rows] == [False, True, True]
    assert "rail.position" in rows[0]["reason"]
    assert all(r["cycle_time"] > 10.0 and r["torque_sum"] > 0 for r in rows[1:])
    assert doc["current"]["offset"] == [0.0, 0.0] and doc["best"] is not None
    assert doc["improvement"]["cycle_time"] >= 0.0
    png = heat_map_png(doc, tmp_path / "hm.png")
    assert png.stat().st_size > 5000
    text = heat_map_text(doc)
    assert text[0][0] == ("x", "red") and text[0][1][0] != "x"
