"""What a hand-guiding nudge does to each released part model (``BrakedPart.guide_step``),
against independent references: the rail moves by the nudge's component along its axis, the
table turns by the tangential arc over the handle radius, and a hexapod's reported slack along
a nudge is never above a brute-force sampling of the same path (so a nudge that passes a limit
anywhere along it is refused) and within GUIDE_RESOLUTION of it.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from sim.cell import parse_config
from sim.cell.parts import PartRegistry, build_parts
from sim.cell.parts.hexapod import GUIDE_RESOLUTION
from sim.cell.scene import build_scene
from sim.cell.world import BulletWorld
from sim.hexapod.kinematics import limit_margins


@pytest.fixture(scope="module")
def parts() -> Iterator[PartRegistry]:
    cfg = parse_config(None)
    with BulletWorld(cfg.physics.time_step, cfg.physics.solver_iterations) as world:
        scene = build_scene(world, cfg)
        registry = build_parts(world, scene, cfg)
        registry.rail.set_position(registry.rail.hold)
        registry.table.set_angle(registry.table.hold)
        yield registry


def test_the_rail_moves_by_the_nudge_along_its_axis_and_undo_puts_it_back(
        parts: PartRegistry) -> None:
    rail = parts.rail
    rail.release()
    x0 = rail.position()
    rng = np.random.default_rng(3)
    for _ in range(20):
        twist = rng.uniform(-0.02, 0.02, 6)
        step = rail.guide_step(twist)
        expected = x0 + float(twist[:3] @ rail.axis)
        lo, hi = rail.travel
        assert step.limit is not None
        assert step.limit.margin == pytest.approx(min(expected - lo, hi - expected))
        step.apply()
        assert rail.position() == pytest.approx(expected, abs=1e-9)
        assert rail.measured == pytest.approx(expected, abs=1e-9)
        step.undo()
        assert rail.position() == pytest.approx(x0, abs=1e-9)
    rail.engage()


def test_the_table_turns_by_the_tangential_arc_over_the_handle_radius(
        parts: PartRegistry) -> None:
    table = parts.table
    table.release()
    a0 = table.angle()
    handle = table.coupling2world()[:3, 3]
    centre = table.centre2world[:3, 3]
    axis = table.centre2world[:3, 2]
    radial = handle - centre - ((handle - centre) @ axis) * axis
    radius = float(np.linalg.norm(radial))
    tangent = np.cross(axis, radial) / radius
    for arc, extra in ((0.01, np.zeros(3)), (-0.03, 0.02 * axis), (0.02, 0.05 * radial)):
        step = table.guide_step(np.concatenate([arc * tangent + extra, [0.0, 0.0, 0.1]]))
        assert step.limit is None
        step.apply()
        assert table.angle() == pytest.approx(a0 + arc / radius, abs=1e-9)
        step.undo()
        assert table.angle() == pytest.approx(a0, abs=1e-9)
    table.engage()


def _brute_force_margin(h, twist: np.ndarray, n: int = 1500) -> float:  # type: ignore[no-untyped-def]
    """The smallest slack over n samples of the coupling's path (scipy rotations)."""
    c0 = h.plate2world() @ h.coupling2plate
    u = np.linspace(0.0, 1.0, n)
    path = np.repeat(c0[None], n, axis=0)
    path[:, :3, 3] += u[:, None] * twist[:3]
    path[:, :3, :3] = Rotation.from_rotvec(u[:, None] * twist[3:]).as_matrix() @ c0[:3, :3]
    tops = h.bodies.world2base @ path @ np.linalg.inv(h.coupling2plate)
    return float(np.min(np.stack(list(limit_margins(h.geometry, tops).values()))))


def test_a_hexapod_nudge_reports_no_more_slack_than_a_brute_force_sampling(
        parts: PartRegistry) -> None:
    rng = np.random.default_rng(7)
    n_refused = n_dense = 0
    for h in parts.hexapods.values():
        h.release()
        plate0 = h.plate2world()
        lift = h.guide_step(np.array([0.0, 0.0, 0.04, 0.0, 0.0, 0.0]))
        assert lift.limit is not None and lift.limit.within
        lift.apply()                                  # near the longest legs
        for _ in range(25):
            twist = np.concatenate([rng.uniform(-0.02, 0.02, 3), rng.uniform(-0.1, 0.1, 3)])
            step = h.guide_step(twist)
            assert step.limit is not None
            brute = _brute_force_margin(h, twist)
            assert step.limit.margin <= brute + 1e-9, (twist, step.limit, brute)
            if step.limit.value is not None:          # sampled: as exact as its resolution
                n_dense += 1
                assert step.limit.margin >= brute - GUIDE_RESOLUTION
            if brute < 0.0:
                assert not step.limit.within
            n_refused += not step.limit.within
        lift.undo()
        assert np.allclose(h.plate2world(), plate0, atol=1e-6)
        h.engage()
    assert n_refused and n_dense, "the seeded nudges never came near a limit"


def test_a_hexapod_nudge_moves_the_plate_with_the_coupling_and_undo_puts_it_back(
        parts: PartRegistry) -> None:
    h = next(iter(parts.hexapods.values()))
    h.release()
    plate0 = h.plate2world()
    c0 = plate0 @ h.coupling2plate
    twist = np.array([0.004, -0.003, 0.002, 0.0, 0.02, -0.03])
    step = h.guide_step(twist)
    step.apply()
    c1 = h.plate2world() @ h.coupling2plate
    assert np.allclose(c1[:3, 3], c0[:3, 3] + twist[:3], atol=1e-6)
    expected = Rotation.from_rotvec(twist[3:]).as_matrix() @ c0[:3, :3]
    assert np.allclose(c1[:3, :3], expected, atol=1e-6)
    step.undo()
    assert np.allclose(h.plate2world(), plate0, atol=1e-6)
    h.engage()
