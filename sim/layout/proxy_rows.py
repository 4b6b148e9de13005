"""Smooth rows of the collision proxy: one CasADi function per part type (legs, plates).

The maths is described in :mod:`sim.layout.collision_proxy`. Each function takes the piece's
planes and vertices as non-differentiated inputs, so one function (and its derivatives) serves
every piece padded to the same size.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from .geometry_shapes import BASE_PLATE_THICKNESS, TOP_PLATE_THICKNESS, ConvexPiece

FloatArray = NDArray[np.float64]

_EPS = 1e-8


def _smax(g: ca.SX, kappa: float) -> ca.SX:
    """Log-sum-exp soft maximum, shifted by the max for stability (>= max)."""
    m = ca.mmax(g)
    return m + ca.log(ca.sum1(ca.exp(kappa * (g - m)))) / kappa


def _smin(g: ca.SX, kappa: float) -> ca.SX:
    """Soft minimum, <= min."""
    return -_smax(-g, kappa)


def _smin0(u: ca.SX) -> ca.SX:
    """Smooth min(0, u), <= min(0, u)."""
    return 0.5 * (u - ca.sqrt(u * u + 1e-10))


def unique_planes(piece: ConvexPiece, tol: float = 1e-7) -> tuple[FloatArray, FloatArray]:
    """Distinct face planes (normals (F, 3), offsets (F,)) of a piece (coplanar faces merged)."""
    key = np.round(np.column_stack([piece.normals, piece.offsets]) / tol) * tol
    _, idx = np.unique(key, axis=0, return_index=True)
    idx = np.sort(idx)
    return piece.normals[idx], piece.offsets[idx]


def _piece_symbols(n_planes: int, n_vertices: int) -> dict[str, ca.SX]:
    return {"R_wb": ca.SX.sym("R_wb", 3, 3), "t_wb": ca.SX.sym("t_wb", 3),
            "normals": ca.SX.sym("normals", 3, n_planes),
            "offsets": ca.SX.sym("offsets", n_planes),
            "vertices": ca.SX.sym("vertices", 3, n_vertices), "centre": ca.SX.sym("centre", 3)}


def _in_base(sym: dict[str, ca.SX]) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
    """Normals (3, F), offsets (1, F), vertices (3, V), centre (3,) in the base frame."""
    Rw, tw = sym["R_wb"], sym["t_wb"]
    n_b = Rw @ sym["normals"]
    o_b = sym["offsets"].T + tw.T @ n_b
    verts = Rw @ sym["vertices"] + ca.repmat(tw, 1, sym["vertices"].shape[1])
    return n_b, o_b, verts, Rw @ sym["centre"] + tw


_DATA = ("normals", "offsets", "vertices", "centre")


def leg_row_function(n_planes: int, n_vertices: int, kappa: float) -> ca.Function:
    """Proxy row of one capsule leg against one (padded) convex piece.

    ``(R_wb[3, 3], t_wb[3], e[3], a[3], radius, normals[3, F], offsets[F], vertices[3, V],
    centre[3]) -> row``: (R_wb, t_wb) = B_i^-1 W_j, the piece in the base frame; e the top
    joint t + R v_t,k and a the base joint v_b,k (base frame, m); the piece data in the
    workpiece frame (pad with :func:`padded_piece`). The row is a lower bound of the signed
    distance (m); only the first three inputs are differentiated.
    """
    sym = _piece_symbols(n_planes, n_vertices)
    e, a, r = ca.SX.sym("e", 3), ca.SX.sym("a", 3), ca.SX.sym("radius")
    n_b, o_b, verts, centre = _in_base(sym)
    gaps = [_smin(ca.vertcat(ca.dot(n_b[:, f], a), ca.dot(n_b[:, f], e)), kappa) - o_b[f] - r
            for f in range(n_planes)]
    # Centre axis: from the leg towards the piece centre, perpendicular to the leg.
    d = e - a
    w = centre - a
    w_perp = w - d * ca.dot(w, d) / ca.dot(d, d)
    u = w_perp / ca.sqrt(ca.dot(w_perp, w_perp) + _EPS)
    gaps.append(_smin((u.T @ verts).T, kappa) - ca.dot(u, a) - r)
    row = _smax(ca.vertcat(*gaps), kappa) - np.log(n_planes + 1) / kappa
    ins = [sym["R_wb"], sym["t_wb"], e, a, r] + [sym[k] for k in _DATA]
    names = ["R_wb", "t_wb", "e", "a", "radius", *_DATA]
    return ca.Function("leg_row", ins, [row], names, ["row"],
                       {"is_diff_in": [True] * 3 + [False] * 6})


def plate_row_function(n_planes: int, n_vertices: int, kappa: float, *, moving: bool
                       ) -> ca.Function:
    """Proxy row of one plate cylinder against one (padded) convex piece.

    ``(R_wb, t_wb, c[3], z[3], radius, z_lo, z_hi, normals, offsets, vertices, centre) -> row``:
    the plate is the cylinder of ``radius`` around axis z through c, from c + z_lo z to
    c + z_hi z (base frame, m). ``moving`` marks c and z as differentiated (top plate); the
    base plate passes constants.
    """
    sym = _piece_symbols(n_planes, n_vertices)
    c, z = ca.SX.sym("c", 3), ca.SX.sym("z", 3)
    rho, z_lo, z_hi = ca.SX.sym("radius"), ca.SX.sym("z_lo"), ca.SX.sym("z_hi")
    n_b, o_b, verts, centre = _in_base(sym)

    def lowest(n: ca.SX) -> ca.SX:
        """min over the cylinder of n . y for |n| <= 1."""
        nz = ca.dot(n, z)
        return ca.dot(n, c) + nz * z_lo + _smin0((z_hi - z_lo) * nz) \
            - rho * ca.sqrt(ca.fmax(ca.dot(n, n) - nz * nz, 0.0) + _EPS)

    gaps = [lowest(n_b[:, f]) - o_b[f] for f in range(n_planes)]
    # Plate normal: the piece above the plate.
    gaps.append(_smin((z.T @ verts).T, kappa) - (ca.dot(z, c) + z_hi))
    # Centre axis: from a point of the plate near the piece centre towards the centre.
    w = centre - c
    w_r = w - z * ca.dot(w, z)
    q = c + w_r * rho / ca.sqrt(ca.dot(w_r, w_r) + rho * rho)
    v = centre - q
    u = v / ca.sqrt(ca.dot(v, v) + _EPS)
    gaps.append(_smin((u.T @ verts).T, kappa) + lowest(-u))
    row = _smax(ca.vertcat(*gaps), kappa) - np.log(n_planes + 2) / kappa
    ins = [sym["R_wb"], sym["t_wb"], c, z, rho, z_lo, z_hi] + [sym[k] for k in _DATA]
    names = ["R_wb", "t_wb", "c", "z", "radius", "z_lo", "z_hi", *_DATA]
    diff = [True, True, moving, moving] + [False] * 7
    return ca.Function("plate_row", ins, [row], names, ["row"], {"is_diff_in": diff})


def padded_piece(piece: ConvexPiece, n_planes: int, n_vertices: int
                 ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Planes (3, F), offsets (F,), vertices (3, V) and centre (3,) padded by repeats.

    Repeated planes and vertices leave every max and min unchanged; the soft maximum's
    correction counts them, so the row stays a lower bound.
    """
    normals, offsets = unique_planes(piece)
    pi = np.resize(np.arange(normals.shape[0]), n_planes)
    vi = np.resize(np.arange(piece.vertices.shape[0]), n_vertices)
    return normals[pi].T, offsets[pi], piece.vertices[vi].T, piece.centre


def proxy_sizes(pieces: Sequence[ConvexPiece]) -> tuple[int, int]:
    """Padded sizes (planes, vertices) serving every piece in ``pieces``."""
    return (max(unique_planes(p)[0].shape[0] for p in pieces),
            max(p.vertices.shape[0] for p in pieces))


class RowFunctions:
    """The three row functions of one padded size, built on first use."""

    def __init__(self, n_planes: int, n_vertices: int, kappa: float) -> None:
        self.sizes = (n_planes, n_vertices)
        self.leg = leg_row_function(n_planes, n_vertices, kappa)
        self.top = plate_row_function(n_planes, n_vertices, kappa, moving=True)
        self.base = plate_row_function(n_planes, n_vertices, kappa, moving=False)

    def row(self, geom: Any, part: int, R_wb: Any, t_wb: Any, R_tb: Any, t_tb: Any,
            data: Sequence[Any]) -> Any:
        """Row of part ``part`` (index into PART_NAMES) for symbolic or numeric poses."""
        if part < 6:
            e = t_tb + R_tb @ ca.DM(np.asarray(geom.top_joints)[part])
            return self.leg(R_wb, t_wb, e, ca.DM(np.asarray(geom.base_joints)[part]),
                            float(geom.leg_radius), *data)
        if part == 6:
            return self.top(R_wb, t_wb, t_tb, R_tb[:, 2], float(geom.top_plate_radius), 0.0,
                            TOP_PLATE_THICKNESS, *data)
        return self.base(R_wb, t_wb, ca.DM.zeros(3), ca.DM([0.0, 0.0, 1.0]),
                         float(geom.base_plate_radius), -BASE_PLATE_THICKNESS, 0.0, *data)
