"""Exact collision verification of a fixture layout with python-fcl (thesis 3.1.4.3, (3.22)).

Every hexapod is six capsule legs (radius ``leg_radius``, joint centre to joint centre) and two
cylindrical plates (see :mod:`sim.layout.geometry_shapes` for the ASSUMED thicknesses); every
workpiece is a union of convex pieces (:class:`~sim.layout.geometry_shapes.ConvexPiece`). In the
configuration for workpiece j only workpiece j is in the cell, so the pairs checked are
(part of hexapod i, piece of workpiece j) for every i, with hexapod i's top plates at T_ij.

Distances are FCL **signed** distances between ``fcl.Convex`` pieces and primitive shapes (GJK
when apart, EPA depth when overlapping), so a penetration is negative. (Mesh BVH models would give
0 for any overlap.) Pieces rigidly attached to a hexapod's own top plate -- the piece that carries
its anchor A_ij and rests on its centring element -- touch that hexapod by design and are
excluded from that hexapod's checks (not from the other hexapods').
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import fcl
import numpy as np
from numpy.typing import NDArray

from skills.rotations import transform_from_pose

from .geometry_shapes import (
    BASE_PLATE_THICKNESS,
    TOP_PLATE_THICKNESS,
    ConvexPiece,
    pieces_from_workpiece,
)
from .verify import top_plates

FloatArray = NDArray[np.float64]

#: Names of the parts of a hexapod, in the order :func:`hexapod_parts` returns them.
PART_NAMES = ("leg1", "leg2", "leg3", "leg4", "leg5", "leg6", "top_plate", "base_plate")
#: A piece whose hull is within this distance of the anchor point A_ij counts as attached (m).
ATTACH_TOLERANCE = 0.005


@dataclass(frozen=True)
class HexapodParts:
    """Collision geometry of one hexapod in one configuration, in the world frame.

    Attributes
    ----------
    leg_ends : ndarray, shape (6, 2, 3)
        Base and top joint centres of each leg, world frame (m).
    leg_radius : float
        Capsule radius (m).
    top2world : ndarray, shape (4, 4)
        Top-plate frame; the plate occupies z in [0, top_thickness] of it.
    base2world : ndarray, shape (4, 4)
        Base frame; the plate occupies z in [-base_thickness, 0] of it.
    top_radius, base_radius, top_thickness, base_thickness : float
        Plate cylinders (m).
    """

    leg_ends: FloatArray
    leg_radius: float
    top2world: FloatArray
    base2world: FloatArray
    top_radius: float
    base_radius: float
    top_thickness: float = TOP_PLATE_THICKNESS
    base_thickness: float = BASE_PLATE_THICKNESS


def hexapod_parts(geom: Any, base2world: FloatArray, top2base: FloatArray) -> HexapodParts:
    """World-frame collision parts of a hexapod (geometry from :mod:`sim.hexapod.geometry`).

    Parameters
    ----------
    geom : HexapodGeometry
        Joint positions, leg radius and plate radii.
    base2world : ndarray, shape (4, 4)
        B_i.
    top2base : ndarray, shape (4, 4)
        T_ij (3.9).
    """
    top2world = base2world @ top2base
    b = geom.base_joints @ base2world[:3, :3].T + base2world[:3, 3]
    t = geom.top_joints @ top2world[:3, :3].T + top2world[:3, 3]
    return HexapodParts(np.stack([b, t], axis=1), float(geom.leg_radius), top2world, base2world,
                        float(geom.top_plate_radius), float(geom.base_plate_radius))


# --- FCL objects ------------------------------------------------------------------------------


def _fcl_transform(T: FloatArray) -> fcl.Transform:
    return fcl.Transform(np.ascontiguousarray(T[:3, :3]), np.ascontiguousarray(T[:3, 3]))


def _frame_along(a: FloatArray, b: FloatArray) -> FloatArray:
    """A frame at the midpoint of a-b whose z axis points from a to b."""
    z = b - a
    z = z / np.linalg.norm(z)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2] = x, np.cross(z, x), z
    T[:3, 3] = 0.5 * (a + b)
    return T


def fcl_parts(parts: HexapodParts) -> list[fcl.CollisionObject]:
    """FCL objects of the parts, in the order of :data:`PART_NAMES`."""
    out = []
    for a, b in parts.leg_ends:
        length = float(np.linalg.norm(b - a))
        out.append(fcl.CollisionObject(fcl.Capsule(parts.leg_radius, length),
                                       _fcl_transform(_frame_along(a, b))))
    lift = np.eye(4)
    lift[2, 3] = 0.5 * parts.top_thickness
    out.append(fcl.CollisionObject(fcl.Cylinder(parts.top_radius, parts.top_thickness),
                                   _fcl_transform(parts.top2world @ lift)))
    drop = np.eye(4)
    drop[2, 3] = -0.5 * parts.base_thickness
    out.append(fcl.CollisionObject(fcl.Cylinder(parts.base_radius, parts.base_thickness),
                                   _fcl_transform(parts.base2world @ drop)))
    return out


def fcl_convex(piece: ConvexPiece) -> fcl.Convex:
    """An ``fcl.Convex`` of a piece (its own frame = workpiece frame)."""
    faces = np.hstack([np.full((piece.faces.shape[0], 1), 3), piece.faces]).ravel()
    return fcl.Convex(np.ascontiguousarray(piece.vertices), int(piece.faces.shape[0]),
                      faces.astype(np.int32))


def signed_distance(o1: fcl.CollisionObject, o2: fcl.CollisionObject
                    ) -> tuple[float, FloatArray, FloatArray]:
    """Signed distance (negative = penetration depth) and the two witness points, world frame."""
    req = fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=True)
    res = fcl.DistanceResult()
    d = fcl.distance(o1, o2, req, res)
    return float(d), np.array(res.nearest_points[0]), np.array(res.nearest_points[1])


# --- verification -----------------------------------------------------------------------------


@dataclass(frozen=True)
class PairDistance:
    """Signed distance of one (hexapod part, workpiece piece) pair in one configuration.

    Attributes
    ----------
    hexapod, workpiece : str
        Names. ``workpiece`` is also the configuration (only that workpiece is mounted).
    part : str
        One of :data:`PART_NAMES`.
    piece : str
        Name of the convex piece.
    distance : float
        Signed distance (m); negative is penetration depth.
    point_part, point_piece : ndarray, shape (3,)
        Witness points in the world frame (m).
    """

    hexapod: str
    part: str
    workpiece: str
    piece: str
    distance: float
    point_part: FloatArray
    point_piece: FloatArray

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON types."""
        return {"hexapod": self.hexapod, "part": self.part, "workpiece": self.workpiece,
                "piece": self.piece, "distance": self.distance,
                "point_part": self.point_part.tolist(), "point_piece": self.point_piece.tolist()}

    def describe(self) -> str:
        """One line naming the pair and its distance."""
        verb = "penetrates" if self.distance < 0 else "is"
        amount = f"{abs(self.distance) * 1000:.1f} mm"
        tail = "" if self.distance < 0 else " away from"
        return (f"{self.hexapod} {self.part} {verb} {amount}{tail} {self.piece} "
                f"(configuration {self.workpiece})")


@dataclass(frozen=True)
class CollisionReport:
    """Result of :func:`verify_scene` / :func:`verify_layout`.

    Attributes
    ----------
    min_clearance : float
        Smallest signed distance over all checked pairs (m); ``inf`` if nothing was checked.
    min_distance : float
        The required clearance Delta of (3.22) (m).
    pair_distances : list of PairDistance
        Every checked pair, sorted by distance.
    violations : list of PairDistance
        Pairs closer than ``min_distance``.
    excluded : list of (str, str, str)
        (hexapod, workpiece, piece) triples skipped because the piece is attached to that
        hexapod's top plate.
    """

    min_clearance: float
    min_distance: float
    pair_distances: list[PairDistance]
    violations: list[PairDistance]
    excluded: list[tuple[str, str, str]] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """True when no pair is closer than ``min_distance``."""
        return not self.violations

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON types (``min_clearance`` is ``None`` when nothing was checked)."""
        mc = self.min_clearance if np.isfinite(self.min_clearance) else None
        return {"min_clearance": mc, "min_distance": self.min_distance, "ok": self.ok,
                "violations": [p.to_dict() for p in self.violations],
                "pair_distances": [p.to_dict() for p in self.pair_distances],
                "excluded": [list(e) for e in self.excluded]}


@dataclass(frozen=True)
class SceneHexapod:
    """One hexapod for :func:`verify_scene`: name, geometry and base pose B_i (4, 4)."""

    name: str
    geometry: Any
    base2world: FloatArray


@dataclass(frozen=True)
class SceneWorkpiece:
    """One workpiece configuration for :func:`verify_scene`.

    Attributes
    ----------
    name : str
        Workpiece name.
    pieces : sequence of ConvexPiece
        Collision pieces in the workpiece frame.
    work2world : ndarray, shape (4, 4)
        W_j.
    top2base : sequence of ndarray, shape (4, 4)
        T_ij for every hexapod i, in the order of the hexapods.
    attached : sequence of set of int
        For every hexapod i, indices of the pieces attached to its top plate.
    """

    name: str
    pieces: Sequence[ConvexPiece]
    work2world: FloatArray
    top2base: Sequence[FloatArray]
    attached: Sequence[set[int]]


def attached_pieces(pieces: Sequence[ConvexPiece], anchor2work: FloatArray,
                    tolerance: float = ATTACH_TOLERANCE) -> set[int]:
    """Indices of the pieces within ``tolerance`` of the anchor point A_ij (workpiece frame)."""
    p = anchor2work[:3, 3]
    return {m for m, piece in enumerate(pieces) if piece.distance_to_point(p) <= tolerance}


def _hexapod_pairs(hexapods: Sequence[SceneHexapod],
                   all_parts: Sequence[Sequence[fcl.CollisionObject]], config: str
                   ) -> list[PairDistance]:
    out = []
    base = PART_NAMES.index("base_plate")
    for i, hi in enumerate(hexapods):
        for m in range(i + 1, len(hexapods)):
            for a, pa in enumerate(all_parts[i]):
                for b, pb in enumerate(all_parts[m]):
                    if a == base and b == base:
                        continue
                    d, wa, wb = signed_distance(pa, pb)
                    out.append(PairDistance(hi.name, PART_NAMES[a], config,
                                            f"{hexapods[m].name}/{PART_NAMES[b]}", d, wa, wb))
    return out


def verify_scene(hexapods: Sequence[SceneHexapod], workpieces: Sequence[SceneWorkpiece],
                 min_distance: float = 0.0, *, hexapod_pairs: bool = False) -> CollisionReport:
    """Exact signed distances of every hexapod part to every workpiece piece (3.22).

    Parameters
    ----------
    hexapods : sequence of SceneHexapod
        The N hexapods.
    workpieces : sequence of SceneWorkpiece
        The M configurations.
    min_distance : float, optional
        Delta of (3.22) (m); pairs closer than this are violations.
    hexapod_pairs : bool, optional
        Also check the parts of every two hexapods against each other in every
        configuration (beyond (3.22); base plate against base plate is left to (3.18)). Such
        pairs are reported with ``piece = "<other hexapod>/<part>"``.

    Returns
    -------
    report : CollisionReport
    """
    pairs: list[PairDistance] = []
    excluded: list[tuple[str, str, str]] = []
    for wp in workpieces:
        if not wp.pieces and not hexapod_pairs:
            continue
        tf = _fcl_transform(wp.work2world)
        objs = [fcl.CollisionObject(fcl_convex(p), tf) for p in wp.pieces]
        all_parts = [fcl_parts(hexapod_parts(hx.geometry, hx.base2world, wp.top2base[i]))
                     for i, hx in enumerate(hexapods)]
        if hexapod_pairs:
            pairs += _hexapod_pairs(hexapods, all_parts, wp.name)
        for i, hx in enumerate(hexapods):
            parts = all_parts[i]
            for m, (piece, obj) in enumerate(zip(wp.pieces, objs, strict=True)):
                if m in wp.attached[i]:
                    excluded.append((hx.name, wp.name, piece.name))
                    continue
                for part_name, part in zip(PART_NAMES, parts, strict=True):
                    d, pa, pb = signed_distance(part, obj)
                    pairs.append(PairDistance(hx.name, part_name, wp.name, piece.name, d, pa, pb))
    pairs.sort(key=lambda p: p.distance)
    min_clear = pairs[0].distance if pairs else float("inf")
    violations = [p for p in pairs if p.distance < min_distance]
    return CollisionReport(min_clear, float(min_distance), pairs, violations, excluded)


def scene_from_layout(problem: Any, bases: FloatArray, workpieces: FloatArray,
                      theta: FloatArray, pieces: Sequence[Sequence[ConvexPiece]] | None = None,
                      attach_tolerance: float = ATTACH_TOLERANCE
                      ) -> tuple[list[SceneHexapod], list[SceneWorkpiece]]:
    """The collision scene of a layout, with top plates re-derived by (3.9).

    Parameters
    ----------
    problem : LayoutProblem
        Geometry, anchors and collision shapes.
    bases : ndarray, shape (N, 6)
        p_b,i (world).
    workpieces : ndarray, shape (M, 6)
        p_w,j (world).
    theta : ndarray, shape (M, N)
        theta_ij (rad).
    pieces : list of list of ConvexPiece, optional
        Pieces per workpiece; loaded from the problem when omitted.
    attach_tolerance : float, optional
        A piece this close to anchor A_ij (m) is attached to hexapod i.
    """
    if pieces is None:
        pieces = [pieces_from_workpiece(w) for w in problem.workpieces]
    T = top_plates(problem, bases, workpieces, theta)
    hexes = [SceneHexapod(h.name, h.geometry, transform_from_pose(bases[i]))
             for i, h in enumerate(problem.hexapods)]
    scene = []
    for j, w in enumerate(problem.workpieces):
        attached = [attached_pieces(pieces[j], transform_from_pose(a.pose), attach_tolerance)
                    for a in w.anchors]
        scene.append(SceneWorkpiece(w.name, list(pieces[j]), transform_from_pose(workpieces[j]),
                                    [T[j, i] for i in range(problem.n_hexapods)], attached))
    return hexes, scene


def verify_layout(problem: Any, solution: Any, *, min_distance: float | None = None,
                  pieces: Sequence[Sequence[ConvexPiece]] | None = None,
                  hexapod_pairs: bool = False) -> CollisionReport:
    """Exact FCL verification of a layout solution against (3.22).

    Parameters
    ----------
    problem : LayoutProblem
        The problem (geometry, anchors, meshes or boxes).
    solution : LayoutSolution
        Bases, workpiece poses and theta; the top plates are re-derived from them (3.9).
    min_distance : float, optional
        Delta (m); default ``problem.collisions["min_distance"]``, else 0.
    pieces : list of list of ConvexPiece, optional
        Pre-loaded pieces per workpiece.
    hexapod_pairs : bool, optional
        Also check hexapods against each other (see :func:`verify_scene`).

    Returns
    -------
    report : CollisionReport
        ``min_clearance`` is the smallest signed distance (m), negative when some part
        penetrates a workpiece.
    """
    if min_distance is None:
        coll = getattr(problem, "collisions", None) or {}
        min_distance = float(coll.get("min_distance", 0.0))
    hexes, scene = scene_from_layout(problem, np.asarray(solution.bases),
                                     np.asarray(solution.workpieces),
                                     np.asarray(solution.theta), pieces)
    return verify_scene(hexes, scene, min_distance, hexapod_pairs=hexapod_pairs)
