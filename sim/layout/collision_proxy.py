"""Smooth collision constraints (3.22) for the CasADi layout programme, and their exact check.

Exact distances between capsules, cylinders and polytopes are not smooth, so inside the
optimiser every (hexapod part, workpiece piece) couple gets one smooth, **conservative** row
(a lower bound of the true signed distance), and the finished layout is verified with exact
FCL signed distances (:mod:`sim.layout.collisions`). :mod:`sim.layout.collision_solve` adds the
rows for the couples that come close only (an active set), which keeps IPOPT iterations cheap.

The row is a separating-axis bound, evaluated in the base frame of hexapod i (where the piece
sits at B_i^-1 W_j and the top plate at T_ij):

    g = smax_a gap_a - ln(n_axes) / kappa  >=  Delta,

gap_a = min over the piece of a . y - max over the part of a . y for a unit (or shorter) axis
a. Any such axis bounds the distance from below, so the largest gap does; ``smax`` is the
log-sum-exp soft maximum (>= max, hence the ln(n)/kappa correction) and every inner min is a
soft minimum (<= min), so g never exceeds the true distance. Candidate axes:

* the outward face normals n_f of the piece (gap = min over the part of n_f . y - o_f);
* a centre axis from the part towards the piece's centre (perpendicular to a leg; from the
  plate point nearest to the centre for a plate), which catches round-on-edge contacts;
* for a plate, its own normal (the piece above the plate).

Supports of the parts: a leg is the capsule of radius r between base joint v_b,k and top joint
t + R v_t,k (max of a . endpoints + r); a plate of radius rho, axis z_p, spanning
[z_lo, z_hi] along it, has min a . y = a . c + min over the span - rho sqrt(|a|^2 - (a . z_p)^2)
(each non-smooth piece replaced by a smooth lower bound). Measured against FCL on random
capsule/cylinder-box configurations with kappa = 1000: never above the exact distance, on
average 5 mm below it within 6 cm of contact (at most 16 mm, next to edges and corners).

Left out (see :func:`proxy_couples`): pieces attached to hexapod i's own top plate, and hexapod
i's top plate against workpiece j when C_i is on the plate axis (the distance is a constant
then; FCL checks it).

Options under ``constraints.collisions`` of the problem file: ``min_distance`` (Delta, m,
default 0.001), ``sharpness`` (kappa, 1/m, default 1000), ``attach_tolerance`` (m, default 0.005),
``screen_distance`` (m, default 0.1; see :func:`collision_builder`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from skills.rotations import transform_from_pose

from .collisions import ATTACH_TOLERANCE, PART_NAMES, attached_pieces, verify_scene
from .collisions import scene_from_layout as _scene
from .errors import ProblemError
from .geometry_shapes import ConvexPiece
from .geometry_shapes import pieces_from_workpiece as _pieces
from .proxy_rows import RowFunctions, padded_piece, proxy_sizes
from .symbolic import rotation_from_euler

FloatArray = NDArray[np.float64]

#: Default soft-max sharpness kappa (1/m): conservative by at most ln(n_axes)/kappa.
DEFAULT_SHARPNESS = 1000.0
_OPTION_KEYS = {"min_distance", "sharpness", "attach_tolerance", "screen_distance"}
#: Default of ``screen_distance`` (m): :func:`collision_builder` constrains the couples closer
#: than this at the initial guess.
DEFAULT_SCREEN_DISTANCE = 0.1


def proxy_distances(geom: Any, piece: ConvexPiece, work2base: FloatArray, top2base: FloatArray,
                    sharpness: float = DEFAULT_SHARPNESS) -> FloatArray:
    """Values of the proxy rows of every part (order of PART_NAMES) against a piece (m).

    Parameters
    ----------
    geom : HexapodGeometry
    piece : ConvexPiece
    work2base : ndarray, shape (4, 4)
        The workpiece in the hexapod's base frame, B_i^-1 W_j.
    top2base : ndarray, shape (4, 4)
        T_ij.
    sharpness : float, optional
        kappa (1/m).

    Returns
    -------
    rows : ndarray, shape (8,)
        Lower bounds of the signed distances of the parts to the piece (m).
    """
    fns = RowFunctions(*proxy_sizes([piece]), sharpness)
    data = [ca.DM(a) for a in padded_piece(piece, *fns.sizes)]
    Rw, tw = ca.DM(work2base[:3, :3]), ca.DM(work2base[:3, 3])
    Rt, tt = ca.DM(top2base[:3, :3]), ca.DM(top2base[:3, 3])
    return np.array([float(fns.row(geom, k, Rw, tw, Rt, tt, data))
                     for k in range(len(PART_NAMES))])


def _options(problem: Any) -> dict[str, float]:
    coll = dict(getattr(problem, "collisions", None) or {})
    unknown = sorted(set(coll) - _OPTION_KEYS)
    if unknown:
        raise ProblemError(f"constraints.collisions.{unknown[0]}: unknown key; expected one of "
                           f"{sorted(_OPTION_KEYS)}")
    out = {"min_distance": float(coll.get("min_distance", 0.001)),
           "sharpness": float(coll.get("sharpness", DEFAULT_SHARPNESS)),
           "attach_tolerance": float(coll.get("attach_tolerance", ATTACH_TOLERANCE)),
           "screen_distance": float(coll.get("screen_distance", DEFAULT_SCREEN_DISTANCE))}
    for key in ("sharpness", "attach_tolerance", "screen_distance"):
        v = out[key]
        if not np.isfinite(v) or v <= 0.0:
            raise ProblemError(f"constraints.collisions.{key}: expected a positive number, "
                               f"got {coll.get(key)!r}")
    return out


@dataclass
class CollisionProxy:
    """Constraint builder of (3.22) for :class:`sim.layout.nlp.LayoutNLP`.

    ``build`` adds one smooth conservative row per (hexapod part, workpiece piece) couple;
    ``verify`` returns the exact FCL margin ``{"collision": min_clearance - Delta}`` and keeps
    the full :class:`~sim.layout.collisions.CollisionReport` in ``last_report``.

    Parameters
    ----------
    problem : LayoutProblem
        Reads the workpieces' meshes or boxes and ``constraints.collisions`` options.
    pieces : list of list of ConvexPiece, optional
        Pre-loaded pieces per workpiece.
    couples : sequence of (j, i, part, m), optional
        Only these couples get rows (default: every couple of :func:`proxy_couples`).
    margin_over : {"all", "constrained"}, optional
        Couples that count in ``verify``'s margin: every couple (default; an unconstrained
        couple that collides makes the layout invalid), or only those with rows (for the
        rounds of :mod:`sim.layout.collision_solve`, which check the rest themselves).
    """

    problem: Any
    pieces: Sequence[Sequence[ConvexPiece]] | None = None
    couples: Sequence[tuple[int, int, int, int]] | None = None
    margin_over: str = "all"
    name: str = "collision"
    options: dict[str, float] = field(init=False)
    last_report: Any = field(init=False, default=None)

    def __post_init__(self) -> None:
        self.options = _options(self.problem)
        if self.pieces is None:
            self.pieces = [_pieces(w) for w in self.problem.workpieces]

    @property
    def min_distance(self) -> float:
        """Delta of (3.22) (m)."""
        return self.options["min_distance"]

    def build(self, problem: Any, variables: Any) -> Any:
        """Rows g >= Delta over the layout variables (a :class:`ConstraintBlock`)."""
        return collision_proxy_constraints(problem, variables, self.pieces, self.options,
                                           self.couples)

    def report(self, problem: Any, bases: FloatArray, workpieces: FloatArray,
               theta: FloatArray) -> Any:
        """Exact FCL :class:`~sim.layout.collisions.CollisionReport` of a layout."""
        hexes, scene = _scene(problem, bases, workpieces, theta, self.pieces,
                              self.options["attach_tolerance"])
        self.last_report = verify_scene(hexes, scene, self.min_distance)
        return self.last_report

    def verify(self, problem: Any, bases: FloatArray, workpieces: FloatArray,
               theta: FloatArray) -> dict[str, float]:
        """Exact margin of (3.22): smallest FCL signed distance minus Delta (m).

        With ``margin_over="constrained"``, only the constrained couples count (the rest are
        in ``last_report``).
        """
        report = self.report(problem, bases, workpieces, theta)
        pairs = report.pair_distances
        if self.couples is not None and self.margin_over == "constrained":
            assert self.pieces is not None  # set in __post_init__
            keys = {(problem.workpieces[j].name, problem.hexapods[i].name, PART_NAMES[k],
                     self.pieces[j][m].name) for j, i, k, m in self.couples}
            pairs = [p for p in pairs if (p.workpiece, p.hexapod, p.part, p.piece) in keys]
        mc = min((p.distance for p in pairs), default=float("inf"))
        return {self.name: float(mc - self.min_distance) if np.isfinite(mc) else float("inf")}


#: A couple (workpiece j, hexapod i, part index into PART_NAMES, piece index m).
Couple = tuple[int, int, int, int]


def proxy_couples(problem: Any, pieces: Sequence[Sequence[ConvexPiece]],
                  attach_tolerance: float = ATTACH_TOLERANCE) -> list[Couple]:
    """Every (workpiece, hexapod, part, piece) couple that gets a proxy row.

    Left out: pieces attached to hexapod i's own top plate, and -- when C_i lies on the plate
    axis -- hexapod i's top plate against workpiece j (it holds it rigidly up to a turn about
    the cone axis, which leaves the plate in place, so their distance is a constant that
    :func:`sim.layout.collisions.verify_layout` checks exactly).
    """
    out: list[Couple] = []
    for j, w in enumerate(problem.workpieces):
        for i, h in enumerate(problem.hexapods):
            attached = attached_pieces(pieces[j], transform_from_pose(w.anchors[i].pose),
                                       attach_tolerance)
            fixed_plate = bool(np.allclose(np.asarray(h.geometry.centering)[[0, 1, 3, 4]], 0.0))
            for m in range(len(pieces[j])):
                if m in attached:
                    continue
                out.extend((j, i, k, m) for k in range(len(PART_NAMES))
                           if not (k == 6 and fixed_plate))
    return out


def collision_proxy_constraints(problem: Any, variables: Any,
                                pieces: Sequence[Sequence[ConvexPiece]] | None = None,
                                options: dict[str, float] | None = None,
                                couples: Sequence[Couple] | None = None) -> Any:
    """The smooth collision rows (3.22) as a :class:`sim.layout.nlp.ConstraintBlock`.

    Parameters
    ----------
    problem : LayoutProblem
        Hexapods, workpieces (anchors, collision shapes), collision options.
    variables : LayoutVariables
        Symbolic bases ``bases[i]`` (6,), workpieces ``workpieces[j]`` (6,) and top plates
        ``top2base[j][i]`` (4, 4) of the programme.
    pieces : list of list of ConvexPiece, optional
        Pieces per workpiece (loaded from the problem when omitted).
    options : dict, optional
        ``min_distance``, ``sharpness``, ``attach_tolerance`` (default: from the problem).
    couples : sequence of (j, i, part, m), optional
        The couples to constrain (default :func:`proxy_couples`: all of them).

    Returns
    -------
    ConstraintBlock
        One row per couple (m), lower bound Delta, upper bound inf, scale 1, labels
        ``{hexapod, workpiece, leg, limit: "collision", part, piece}``.
    """
    from .nlp import ConstraintBlock

    opts = options or _options(problem)
    if pieces is None:
        pieces = [_pieces(w) for w in problem.workpieces]
    if couples is None:
        couples = proxy_couples(problem, pieces, opts["attach_tolerance"])
    used = sorted({(j, m) for j, _, _, m in couples})
    if not used:
        return ConstraintBlock(ca.MX(0, 1), np.zeros(0), np.zeros(0), [], np.zeros(0))
    fns = RowFunctions(*proxy_sizes([pieces[j][m] for j, m in used]), opts["sharpness"])
    data = {(j, m): [ca.DM(a) for a in padded_piece(pieces[j][m], *fns.sizes)]
            for j, m in used}
    pb, pw = ca.SX.sym("pb", 6), ca.SX.sym("pw", 6)
    Rb, Rw = rotation_from_euler(pb), rotation_from_euler(pw)
    w2b = ca.Function("work2base", [pb, pw], [Rb.T @ Rw, Rb.T @ (pw[:3] - pb[:3])])
    poses: dict[tuple[int, int], tuple[Any, Any]] = {}
    rows, labels = [], []
    for j, i, k, m in couples:
        if (j, i) not in poses:
            poses[j, i] = w2b(variables.bases[i], variables.workpieces[j])
        R_wb, t_wb = poses[j, i]
        T = variables.top2base[j][i]
        h, w = problem.hexapods[i], problem.workpieces[j]
        rows.append(fns.row(h.geometry, k, R_wb, t_wb, T[:3, :3], T[:3, 3], data[j, m]))
        labels.append({"hexapod": h.name, "workpiece": w.name, "leg": k + 1 if k < 6 else None,
                       "limit": "collision", "part": PART_NAMES[k],
                       "piece": pieces[j][m].name})
    n = len(labels)
    return ConstraintBlock(ca.vertcat(*rows), np.full(n, opts["min_distance"]),
                           np.full(n, np.inf), labels, np.ones(n))


def screened_couples(problem: Any, pieces: Sequence[Sequence[ConvexPiece]],
                     bases: FloatArray, workpieces: FloatArray, theta: FloatArray,
                     distance: float, attach_tolerance: float = ATTACH_TOLERANCE
                     ) -> list[Couple]:
    """The couples of :func:`proxy_couples` closer than ``distance`` (m) at a layout (FCL)."""
    hexes, scene = _scene(problem, bases, workpieces, theta, pieces, attach_tolerance)
    report = verify_scene(hexes, scene)
    dist = {(p.workpiece, p.hexapod, p.part, p.piece): p.distance
            for p in report.pair_distances}
    return [c for c in proxy_couples(problem, pieces, attach_tolerance)
            if dist.get((problem.workpieces[c[0]].name, problem.hexapods[c[1]].name,
                         PART_NAMES[c[2]], pieces[c[0]][c[3]].name), -np.inf) < distance]


def collision_builder(problem: Any) -> CollisionProxy | None:
    """A single-solve :class:`CollisionProxy` when ``constraints.collisions`` is set, else None.

    Rows go to the couples closer than ``screen_distance`` (default 0.1 m) at the thesis's
    initial guess (:func:`sim.layout.start.thesis_guess`); ``verify`` still counts every couple
    exactly. :func:`sim.layout.collision_solve.optimise_with_collisions` is the more robust
    path (it re-screens at each solution).
    """
    if getattr(problem, "collisions", None) is None:
        return None
    from .start import thesis_guess

    proxy = CollisionProxy(problem)
    assert proxy.pieces is not None  # set in __post_init__
    proxy.couples = screened_couples(problem, proxy.pieces, *thesis_guess(problem),
                                     proxy.options["screen_distance"],
                                     proxy.options["attach_tolerance"])
    return proxy
