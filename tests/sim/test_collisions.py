"""Exact collision verification (FCL signed distances) and the smooth proxy of (3.22)."""

from __future__ import annotations

import struct
from pathlib import Path

import fcl
import numpy as np
import pytest
import yaml

from sim.hexapod import default_geometry, neutral_top2base
from sim.layout.collision_proxy import proxy_distances
from sim.layout.collision_solve import optimise_with_collisions
from sim.layout.collisions import (
    PART_NAMES,
    HexapodParts,
    SceneHexapod,
    SceneWorkpiece,
    attached_pieces,
    fcl_convex,
    fcl_parts,
    hexapod_parts,
    signed_distance,
    verify_layout,
    verify_scene,
)
from sim.layout.examples_headlights import headlights_problem, x07_pieces, x82_pieces
from sim.layout.geometry_shapes import (
    ShapeFileError,
    box_vertices,
    load_mesh_pieces,
    piece_from_points,
)
from sim.layout.optimise import optimise
from sim.layout.problem import load_problem, problem_from_dict
from skills.rotations import transform_from_pose

BOX = piece_from_points(box_vertices([0.2, 0.2, 0.2]), "cube")  # |x|, |y|, |z| <= 0.1


def _far_parts(legs: list[tuple[list[float], list[float]]], radius: float = 0.01) -> HexapodParts:
    """Parts with the given legs (the rest far away) and plates 10 m away."""
    ends = np.full((6, 2, 3), 10.0)
    ends[:, 1, 2] += 0.2
    for k, (a, b) in enumerate(legs):
        ends[k] = [a, b]
    far = np.eye(4)
    far[:3, 3] = [10.0, 10.0, 10.0]
    return HexapodParts(ends, radius, far.copy(), far.copy(), 0.05, 0.05)


def _box_object() -> fcl.CollisionObject:
    return fcl.CollisionObject(fcl_convex(BOX), fcl.Transform())


@pytest.mark.parametrize("gap", [0.3, 0.05, 0.011])
def test_capsule_parallel_to_face_matches_analytic_distance(gap: float) -> None:
    # Vertical capsule at x = 0.1 + gap beside the face x = 0.1: distance = gap - r.
    parts = fcl_parts(_far_parts([([0.1 + gap, 0.0, -0.05], [0.1 + gap, 0.0, 0.05])]))
    d, p_leg, p_box = signed_distance(parts[0], _box_object())
    assert d == pytest.approx(gap - 0.01, abs=2e-5)  # GJK tolerance
    assert p_box[0] == pytest.approx(0.1, abs=1e-6)


def test_capsule_off_an_edge_matches_the_point_segment_formula() -> None:
    # Capsule parallel to the box's z edge at (0.1, 0.1), offset diagonally by (0.03, 0.04).
    a, b = [0.13, 0.14, -0.05], [0.13, 0.14, 0.05]
    parts = fcl_parts(_far_parts([(a, b)], radius=0.005))
    d, _, _ = signed_distance(parts[0], _box_object())
    assert d == pytest.approx(np.hypot(0.03, 0.04) - 0.005, abs=2e-5)


def test_penetration_is_negative_with_its_depth() -> None:
    # Capsule axis 0.02 inside the face x = 0.1: depth = 0.02 + r.
    parts = fcl_parts(_far_parts([([0.08, 0.0, -0.05], [0.08, 0.0, 0.05])]))
    d, _, _ = signed_distance(parts[0], _box_object())
    assert d == pytest.approx(-(0.02 + 0.01), abs=1e-4)


def test_plate_below_a_box_matches_the_vertical_gap() -> None:
    geom = default_geometry()
    base = np.eye(4)
    T = neutral_top2base(geom)
    parts = hexapod_parts(geom, base, T)
    # Cube resting 0.04 m above the top plate's upper face (top frame z in [0, 0.015]).
    W = np.eye(4)
    W[2, 3] = geom.neutral_height + 0.015 + 0.04 + 0.1
    obj = fcl.CollisionObject(fcl_convex(BOX), fcl.Transform(W[:3, :3], W[:3, 3]))
    d, _, _ = signed_distance(fcl_parts(parts)[6], obj)
    assert d == pytest.approx(0.04, abs=2e-5)


def _scene_with_tab() -> tuple[list[SceneHexapod], SceneWorkpiece]:
    """Two hexapods; a workpiece whose tab rests on H1's top plate and whose block overlaps
    H2's top plate by 5 mm."""
    geom = default_geometry()
    T = neutral_top2base(geom)
    B1 = np.eye(4)
    B2 = np.eye(4)
    B2[0, 3] = 0.5
    plate_top = geom.neutral_height + 0.015
    tab = piece_from_points(box_vertices([0.04, 0.04, 0.02], _at(0.0, 0.0, plate_top + 0.01)),
                            "W/tab")
    block = piece_from_points(box_vertices([0.1, 0.1, 0.05], _at(0.5, 0.0, plate_top + 0.02)),
                              "W/block")
    anchor = _at(0.0, 0.0, plate_top)
    pieces = [tab, block]
    hexes = [SceneHexapod("H1", geom, B1), SceneHexapod("H2", geom, B2)]
    attached = [attached_pieces(pieces, anchor), attached_pieces(pieces, _at(9.0, 9.0, 9.0))]
    return hexes, SceneWorkpiece("W", pieces, np.eye(4), [T, T], attached)


def _at(x: float, y: float, z: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = [x, y, z]
    return T


def test_pieces_on_the_own_top_plate_are_excluded_only_for_that_hexapod() -> None:
    hexes, wp = _scene_with_tab()
    assert wp.attached[0] == {0} and wp.attached[1] == set()
    report = verify_scene(hexes, [wp], min_distance=0.001)
    assert ("H1", "W", "W/tab") in report.excluded
    checked = {(p.hexapod, p.piece) for p in report.pair_distances}
    assert ("H1", "W/tab") not in checked
    assert ("H2", "W/tab") in checked and ("H1", "W/block") in checked
    # The block penetrates H2's top plate: 0.02 - 0.025 = -5 mm.
    worst = report.violations[0]
    assert (worst.hexapod, worst.part, worst.piece) == ("H2", "top_plate", "W/block")
    assert worst.distance == pytest.approx(-0.005, abs=1e-6)
    assert report.min_clearance == pytest.approx(-0.005, abs=1e-6)
    assert not report.ok
    assert "penetrates 5.0 mm" in worst.describe()
    d = report.to_dict()
    assert d["min_clearance"] == report.min_clearance and len(d["violations"]) >= 1


def test_proxy_rows_are_lower_bounds_of_the_exact_distance() -> None:
    geom = default_geometry()
    rng = np.random.default_rng(7)
    piece = piece_from_points(box_vertices([0.1, 0.06, 0.08]), "box")
    close = []
    for _ in range(40):
        W = transform_from_pose(np.concatenate(
            [rng.uniform(-0.2, 0.2, 2), rng.uniform(0.0, 0.35, 1), rng.uniform(-1, 1, 3)]))
        T = neutral_top2base(geom) @ transform_from_pose(np.concatenate(
            [rng.uniform(-0.03, 0.03, 3), rng.uniform(-0.2, 0.2, 3)]))
        proxy = proxy_distances(geom, piece, W, T)
        obj = fcl.CollisionObject(fcl_convex(piece), fcl.Transform(W[:3, :3], W[:3, 3]))
        exact = np.array([signed_distance(p, obj)[0]
                          for p in fcl_parts(hexapod_parts(geom, np.eye(4), T))])
        assert np.all(proxy <= exact + 1e-7), (proxy - exact).max()
        close += list((exact - proxy)[(exact > 0.0) & (exact < 0.06)])
    # Tight enough to be useful: a few millimetres on average near contact.
    assert close and float(np.mean(close)) < 0.015


def test_shipped_meshes_match_their_generator() -> None:
    for name, pieces in (("x07.stl", x07_pieces()), ("x82.stl", x82_pieces())):
        loaded = load_mesh_pieces(name, name[:3].upper())
        assert [p.name for p in loaded] == [p.name for p in pieces]
        for a, b in zip(loaded, pieces, strict=True):
            np.testing.assert_allclose(np.sort(a.vertices, axis=0), np.sort(b.vertices, axis=0),
                                       atol=1e-8)


def test_binary_stl_components_become_convex_pieces(tmp_path: Path) -> None:
    tris = []
    for centre in ([0.0, 0.0, 0.0], [1.0, 0.0, 0.0]):
        cube = piece_from_points(box_vertices([0.2, 0.2, 0.2], _at(*centre)), "c")
        tris += [cube.vertices[f] for f in cube.faces]
    data = b"\0" * 80 + struct.pack("<I", len(tris))
    for t in tris:
        data += struct.pack("<12fH", 0, 0, 0, *np.asarray(t, dtype=np.float32).ravel(), 0)
    path = tmp_path / "two.stl"
    path.write_bytes(data)
    pieces = load_mesh_pieces(str(path), "two")
    assert len(pieces) == 2
    assert sorted(round(float(p.centre[0]), 6) for p in pieces) == [0.0, 1.0]
    with pytest.raises(ShapeFileError, match="mesh"):
        load_mesh_pieces(str(tmp_path / "missing.stl"), "x")


def test_headlights_collide_without_constraints_and_clear_with_them() -> None:
    problem = problem_from_dict(headlights_problem())
    plain = optimise(problem)
    assert plain.status == "optimal"
    naive = verify_layout(problem, plain)
    assert naive.min_clearance < 0.0  # thesis Fig. 4.12: the kinematic optimum collides
    solved = optimise_with_collisions(problem)
    assert solved.status == "optimal" and solved.max_violation <= 1e-8
    exact = verify_layout(problem, solved)
    assert exact.ok and exact.min_clearance >= 0.001
    assert solved.min_clearance == pytest.approx(exact.min_clearance)
    assert solved.margins["collision"] >= 0.0
    assert set(PART_NAMES) >= {p.part for p in exact.pair_distances}


def test_hexapod_pairs_are_checked_on_request_without_base_plate_pairs() -> None:
    hexes, wp = _scene_with_tab()
    plain = verify_scene(hexes, [wp])
    both = verify_scene(hexes, [wp], hexapod_pairs=True)
    extra = [p for p in both.pair_distances if p.piece.startswith("H2/")]
    assert not any(p.piece.startswith("H2/") for p in plain.pair_distances)
    assert len(extra) == 8 * 8 - 1  # every part pair but base plate - base plate
    assert all(p.hexapod == "H1" for p in extra)
    # Leg 1 of H2 is leg 1 of H1 shifted by v = (0.5, 0, 0): parallel capsules whose axes are
    # |v - (v . u) u| apart (u along the leg; their projections overlap).
    geom = default_geometry()
    leg = geom.top_joints[0] + [0.0, 0.0, geom.neutral_height] - geom.base_joints[0]
    u = leg / np.linalg.norm(leg)
    v = np.array([0.5, 0.0, 0.0])
    assert abs(v @ u) < np.linalg.norm(leg)
    expected = np.linalg.norm(v - (v @ u) * u) - 2 * geom.leg_radius
    legs = [p for p in extra if p.part == "leg1" and p.piece == "H2/leg1"]
    np.testing.assert_allclose(legs[0].distance, expected, atol=2e-5)


def test_headlights_problem_round_trips_through_yaml(tmp_path: Path) -> None:
    d = headlights_problem()
    path = tmp_path / "headlights.yaml"
    path.write_text(yaml.safe_dump(d, sort_keys=False))
    problem = load_problem(path)  # meshes resolve to the shipped files
    assert [w.name for w in problem.workpieces] == ["X07", "X82"]
    assert problem.n_hexapods == 3 and problem.collisions == {"min_distance": 0.001}
    assert all(len(w.anchors) == 3 for w in problem.workpieces)
    assert "collisions" not in headlights_problem(collisions=False)["constraints"]
