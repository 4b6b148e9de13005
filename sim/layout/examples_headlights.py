"""Two-headlight example for the collision case of thesis 4.2.3 (Figs. 4.11-4.13).

Two automotive headlight housings, a smaller X07 and a bigger X82, are held in turn by the same
three passive hexapods; each housing rests on three centring cones under mounting tabs. No CAD
data of the real parts is public, so both housings are APPROXIMATED by a few convex pieces of
plausible size (a housing is roughly a 0.35 x 0.25 x 0.2 m shell, treated as solid for collision
because the legs cannot reach inside): a rear shell, a front lens, bulb sockets, a connector or
adjuster, and one mounting tab per anchor whose bottom face carries the anchor A_ij. The tabs
stick out sideways at the top of the housing, so the body hangs between the three hexapods,
next to their top plates (>= 1 cm away: the plate holding a housing is rigid to it) and their
legs. The tabs are the pieces attached to the hexapods' top plates (excluded from that
hexapod's collision checks). X07 and X82 differ in shape and in their anchor triangles
(sides 0.42-0.46 m vs 0.44-0.49 m), so the top plates must be reconfigured between them.

As in thesis Fig. 4.12, the kinematically optimal layout without (3.22) collides (legs of H1
and H2 cut into the lenses by a few mm); with (3.22) the hexapods turn about their axes
(a free motion for conical anchors) and the layout clears every part.

Workpiece frame: x forward (light direction), y left, z up; anchors lie near z = 0. The meshes
are shipped as ``sim/layout/data/x07.stl`` and ``x82.stl`` (one closed convex shell per piece);
:func:`write_meshes` regenerates them from :func:`x07_pieces` and :func:`x82_pieces`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray

from .geometry_shapes import (
    ConvexPiece,
    box_vertices,
    cylinder_vertices,
    piece_from_points,
    stl_bytes_from_pieces,
)

FloatArray = NDArray[np.float64]

#: Anchor points A_ij of X07 (workpiece frame, m), hexapods H1, H2, H3.
X07_ANCHORS = ((0.15, 0.20, 0.0), (0.13, -0.22, 0.0), (-0.26, 0.0, 0.0))
#: Anchor points A_ij of X82 (workpiece frame, m), hexapods H1, H2, H3.
X82_ANCHORS = ((0.17, 0.21, 0.0), (0.14, -0.23, 0.01), (-0.28, 0.03, -0.01))


def _box(lo: tuple[float, float, float], hi: tuple[float, float, float]) -> FloatArray:
    c = 0.5 * (np.asarray(lo) + np.asarray(hi))
    T = np.eye(4)
    T[:3, 3] = c
    return box_vertices(np.asarray(hi) - np.asarray(lo), T)


def _tab(anchor: tuple[float, float, float], towards: tuple[float, float], name: str
         ) -> ConvexPiece:
    """A mounting tab: a 40 x 40 x 15 mm pad whose bottom face centre is the anchor, joined
    to the top of the housing wall at ``towards`` (x, y)."""
    ax, ay, az = anchor
    pad = _box((ax - 0.02, ay - 0.02, az), (ax + 0.02, ay + 0.02, az + 0.015))
    tx, ty = towards
    wall = _box((tx - 0.02, ty - 0.02, az), (tx + 0.02, ty + 0.02, az + 0.02))
    return piece_from_points(np.vstack([pad, wall]), name)


def _lens(x_back: float, x_front: float, y_range: tuple[float, float],
          z_range: tuple[float, float], sweep: float, name: str) -> ConvexPiece:
    """Front lens: a slab bulged forward and swept back by ``sweep`` (m) towards -y."""
    y = np.linspace(y_range[0], y_range[1], 5)
    u = (y - y_range[0]) / (y_range[1] - y_range[0])
    front = x_front - sweep * (1.0 - u) ** 2
    pts = []
    for z, dz in zip(np.linspace(z_range[0], z_range[1], 3), (0.0, 0.015, 0.0), strict=True):
        pts.extend([[xf + dz, yy, z] for xf, yy in zip(front, y, strict=True)])
        pts.extend([[x_back, yy, z] for yy in y_range])
    return piece_from_points(np.asarray(pts), name)


def _socket(radius: float, x_range: tuple[float, float], y: float, z: float, name: str
            ) -> ConvexPiece:
    """A bulb socket: an octagonal prism along x."""
    return piece_from_points(cylinder_vertices(radius, x_range, 8, (y, z))[:, [2, 0, 1]], name)


def x07_pieces() -> list[ConvexPiece]:
    """Convex pieces of the smaller housing X07 (about 0.33 x 0.24 x 0.2 m), workpiece frame.

    The mounting tabs stick out sideways at the top of the housing (z = 0); the body hangs
    below them, between the three hexapods, down to z = -0.18 m.
    """
    body = np.vstack([_box((-0.14, -0.11, -0.16), (0.09, 0.11, 0.02)),
                      _box((-0.12, -0.09, -0.18), (0.07, 0.09, -0.16))])
    pieces = [
        piece_from_points(body, "X07/shell"),
        _lens(0.09, 0.17, (-0.11, 0.10), (-0.15, 0.02), 0.05, "X07/lens"),
        _socket(0.035, (-0.17, -0.14), 0.07, -0.07, "X07/bulb_socket"),
        piece_from_points(_box((-0.06, -0.10, -0.22), (-0.01, -0.05, -0.18)), "X07/connector"),
    ]
    walls = ((0.07, 0.09), (0.07, -0.09), (-0.12, 0.0))
    for k, (anchor, wall) in enumerate(zip(X07_ANCHORS, walls, strict=True)):
        pieces.append(_tab(anchor, wall, f"X07/tab{k + 1}"))
    return pieces


def x82_pieces() -> list[ConvexPiece]:
    """Convex pieces of the bigger housing X82 (about 0.38 x 0.27 x 0.21 m), workpiece frame."""
    body = np.vstack([_box((-0.16, -0.12, -0.17), (0.10, 0.12, 0.03)),
                      _box((-0.17, -0.08, -0.12), (-0.16, 0.10, 0.02))])
    pieces = [
        piece_from_points(body, "X82/shell"),
        _lens(0.10, 0.19, (-0.13, 0.11), (-0.16, 0.03), 0.07, "X82/lens"),
        _socket(0.03, (-0.19, -0.16), -0.08, -0.06, "X82/low_beam_socket"),
        _socket(0.025, (-0.18, -0.16), 0.10, -0.05, "X82/high_beam_socket"),
        piece_from_points(_box((0.00, 0.04, -0.23), (0.06, 0.09, -0.17)), "X82/adjuster"),
    ]
    walls = ((0.08, 0.10), (0.07, -0.10), (-0.15, 0.03))
    for k, (anchor, wall) in enumerate(zip(X82_ANCHORS, walls, strict=True)):
        pieces.append(_tab(anchor, wall, f"X82/tab{k + 1}"))
    return pieces


def write_meshes(directory: Path) -> list[Path]:
    """Write ``x07.stl`` and ``x82.stl`` (ASCII, metres, workpiece frame) into ``directory``."""
    out = []
    for name, pieces in (("x07", x07_pieces()), ("x82", x82_pieces())):
        path = directory / f"{name}.stl"
        path.write_bytes(stl_bytes_from_pieces(pieces))
        out.append(path)
    return out


def _anchor_entries(anchors: tuple[tuple[float, float, float], ...]) -> list[dict[str, Any]]:
    return [{"pose": [float(a[0]), float(a[1]), float(a[2]), 0.0, 0.0, 0.0], "conical": True}
            for a in anchors]


def headlights_problem(*, collisions: bool = True) -> dict[str, Any]:
    """The two-headlight layout problem (3 hexapods, X07 and X82) as a plain mapping.

    Parameters
    ----------
    collisions : bool, optional
        Include the collision constraints (3.22) with Delta = 1 mm as in 4.2.3.

    Returns
    -------
    problem : dict
        Keys of :mod:`sim.layout.problem`; meshes are resolved next to the problem file first,
        then from the shipped ``sim/layout/data``. Bases lie on the table (z = a = b = 0, 3.19),
        inside a 0.8 m square, at least 0.28 m apart (3.18); workpieces within +-0.1 m and
        +-0.2 rad of their desired pose (3.20).
    """
    planar = {"x": [-0.4, 0.4], "y": [-0.4, 0.4], "z": [0.0, 0.0], "a": [0.0, 0.0],
              "b": [0.0, 0.0]}
    hexapods = [{"name": f"H{i + 1}", "base_bounds": dict(planar)} for i in range(3)]
    desired = [0.0, 0.0, 0.30, 0.0, 0.0, 0.0]
    pose_bounds = {"x": [-0.1, 0.1], "y": [-0.1, 0.1], "z": [0.2, 0.4], "a": [-0.2, 0.2],
                   "b": [-0.2, 0.2], "g": [-0.3, 0.3]}
    workpieces = [
        {"name": "X07", "desired_pose": list(desired), "anchors": _anchor_entries(X07_ANCHORS),
         "pose_bounds": dict(pose_bounds), "mesh": "x07.stl"},
        {"name": "X82", "desired_pose": list(desired), "anchors": _anchor_entries(X82_ANCHORS),
         "pose_bounds": dict(pose_bounds), "mesh": "x82.stl"},
    ]
    constraints: dict[str, Any] = {"min_base_distance": 0.28}
    if collisions:
        constraints["collisions"] = {"min_distance": 0.001}
    return {
        "name": "headlights",
        "description": ("Two automotive headlight housings (X07, X82; approximate convex-piece "
                        "meshes) on three passive hexapods, thesis 4.2.3"),
        "hexapods": hexapods,
        "workpieces": workpieces,
        "weights": {"orientation": 0.1, "workpiece": 1.0},
        "constraints": constraints,
        "solver": {"starts": 1, "seed": 0, "max_iterations": 500},
    }


def headlights_yaml(*, collisions: bool = True) -> str:
    """YAML text of :func:`headlights_problem` (``cell layout example headlights``)."""
    return yaml.safe_dump(headlights_problem(collisions=collisions), sort_keys=False,
                          default_flow_style=None, width=100)
