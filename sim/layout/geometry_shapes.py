"""Convex pieces of workpieces and the collision parts of a hexapod (thesis 3.1.4.3).

A workpiece is a union of convex pieces: boxes, inline vertex lists, or the connected components
of a mesh file (STL or OBJ; each component is replaced by its convex hull, so a mesh made of
several closed convex shells is represented exactly and no convex decomposition is needed). A
hexapod is six capsule legs and two cylindrical plates. All sizes are in metres.

ASSUMED plate thicknesses (no dimensions of the real hexapod are published): the base plate is a
cylinder of :data:`BASE_PLATE_THICKNESS` just below the base joint plane (z in [-h, 0] of the base
frame); the top plate a cylinder of :data:`TOP_PLATE_THICKNESS` just above the top joint plane
(z in [0, h] of the top-plate frame), under the centring element C_i.
"""

from __future__ import annotations

import os
import struct
from dataclasses import dataclass
from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import ConvexHull, QhullError

from skills.rotations import transform_from_pose

from .errors import LayoutError

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: ASSUMED base plate thickness (m), below the base joint plane.
BASE_PLATE_THICKNESS = 0.02
#: ASSUMED top plate thickness (m), above the top joint plane.
TOP_PLATE_THICKNESS = 0.015
#: Package holding the shipped meshes.
DATA_PACKAGE = "sim.layout.data"


class ShapeFileError(LayoutError):
    """A workpiece's collision geometry is missing or malformed (the message names the key)."""


@dataclass(frozen=True, eq=False)
class ConvexPiece:
    """One convex piece of a workpiece, in the workpiece frame.

    Attributes
    ----------
    name : str
        Label used in reports (e.g. ``"X07/lens"``).
    vertices : ndarray, shape (V, 3)
        Hull vertices in the workpiece frame (m).
    faces : ndarray, shape (F, 3)
        Outward-oriented triangles indexing ``vertices``.
    normals : ndarray, shape (F, 3)
        Unit outward face normals; with ``offsets`` the hull is {x : normals x <= offsets}.
    offsets : ndarray, shape (F,)
        Plane offsets (m).
    """

    name: str
    vertices: FloatArray
    faces: IntArray
    normals: FloatArray
    offsets: FloatArray

    @property
    def centre(self) -> FloatArray:
        """Mean of the vertices, shape (3,) (m)."""
        return np.asarray(self.vertices.mean(axis=0))

    def distance_to_point(self, point: ArrayLike) -> float:
        """Euclidean distance from ``point`` (3,) to the piece, 0 inside (m)."""
        p = np.asarray(point, dtype=np.float64)
        if np.all(self.normals @ p - self.offsets <= 1e-12):
            return 0.0
        # Outside: distance to the nearest triangle.
        return float(np.min([_point_triangle_distance(p, self.vertices[f]) for f in self.faces]))


def _point_triangle_distance(p: FloatArray, tri: FloatArray) -> float:
    """Distance from a point to a triangle (Ericson, Real-Time Collision Detection, 5.1.5)."""
    a, b, c = tri
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = ab @ ap, ac @ ap
    if d1 <= 0 and d2 <= 0:
        return float(np.linalg.norm(ap))
    bp = p - b
    d3, d4 = ab @ bp, ac @ bp
    if d3 >= 0 and d4 <= d3:
        return float(np.linalg.norm(bp))
    vc = d1 * d4 - d3 * d2
    if vc <= 0 and d1 >= 0 and d3 <= 0:
        return float(np.linalg.norm(ap - d1 / (d1 - d3) * ab))
    cp = p - c
    d5, d6 = ab @ cp, ac @ cp
    if d6 >= 0 and d5 <= d6:
        return float(np.linalg.norm(cp))
    vb = d5 * d2 - d1 * d6
    if vb <= 0 and d2 >= 0 and d6 <= 0:
        return float(np.linalg.norm(ap - d2 / (d2 - d6) * ac))
    va = d3 * d6 - d5 * d4
    if va <= 0 and (d4 - d3) >= 0 and (d5 - d6) >= 0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return float(np.linalg.norm(p - (b + w * (c - b))))
    denom = 1.0 / (va + vb + vc)
    v, w = vb * denom, vc * denom
    return float(np.linalg.norm(p - (a + ab * v + ac * w)))


def piece_from_points(points: ArrayLike, name: str) -> ConvexPiece:
    """The convex hull of a point set as a :class:`ConvexPiece`.

    Parameters
    ----------
    points : array-like, shape (n, 3)
        Points in the workpiece frame (m), n >= 4, not coplanar.
    name : str
        Label of the piece.

    Raises
    ------
    ShapeFileError
        When the points do not span a volume.
    """
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] < 4 or not np.all(np.isfinite(pts)):
        raise ShapeFileError(
            f"Expected piece {name!r} as >= 4 finite points of shape (n, 3), got shape "
            f"{pts.shape}")
    try:
        hull = ConvexHull(pts)
    except QhullError as exc:
        raise ShapeFileError(
            f"Expected piece {name!r} to span a volume, got flat or degenerate points: "
            f"{str(exc).splitlines()[0]}") from None
    used = np.unique(hull.simplices)
    remap = -np.ones(pts.shape[0], dtype=np.int64)
    remap[used] = np.arange(used.size)
    verts = pts[used]
    faces = remap[hull.simplices]
    normals = hull.equations[:, :3]
    offsets = -hull.equations[:, 3]
    # Orient every triangle outwards (qhull's simplices are not consistently ordered).
    tri = verts[faces]
    n_tri = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    flip = np.einsum("ij,ij->i", n_tri, normals) < 0
    faces[flip] = faces[flip][:, [0, 2, 1]]
    return ConvexPiece(name, verts, faces.astype(np.int64), normals, offsets)


def box_vertices(size: ArrayLike, box2work: FloatArray | None = None) -> FloatArray:
    """Corners of a box of edge lengths ``size`` (3,) centred at its frame, shape (8, 3)."""
    half = 0.5 * np.asarray(size, dtype=np.float64)
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)],
                       dtype=np.float64) * half
    if box2work is None:
        return corners
    return corners @ box2work[:3, :3].T + box2work[:3, 3]


def cylinder_vertices(radius: float, z_range: tuple[float, float], n_sides: int = 12,
                      centre_xy: tuple[float, float] = (0.0, 0.0)) -> FloatArray:
    """Vertices of a prism with ``n_sides`` approximating a z-aligned cylinder, shape (2n, 3)."""
    az = np.linspace(0.0, 2.0 * np.pi, n_sides, endpoint=False)
    ring = np.stack([centre_xy[0] + radius * np.cos(az), centre_xy[1] + radius * np.sin(az)], 1)
    return np.vstack([np.column_stack([ring, np.full(n_sides, z)]) for z in z_range])


# --- mesh files -------------------------------------------------------------------------------


def _read_stl(data: bytes) -> list[tuple[str, FloatArray]]:
    """Triangles of an ASCII or binary STL: (solid name, (T, 3, 3) array) per ``solid`` block.

    Raises
    ------
    ValueError
        When a binary STL is shorter than its 84-byte header or its triangle count says
        (a lying header), or an ASCII vertex is not three numbers.
    """
    if data[:5].lower() == b"solid" and b"facet" in data[:1024]:
        text = data.decode("ascii", errors="replace")
        blocks = []
        for block in text.split("endsolid"):
            words = block.split()
            verts = [[float(words[i + 1]), float(words[i + 2]), float(words[i + 3])]
                     for i, w in enumerate(words) if w == "vertex"]
            k = words.index("solid") if "solid" in words else -1
            label = words[k + 1] if 0 <= k < len(words) - 1 and words[k + 1] != "facet" else ""
            if verts:
                blocks.append((label, np.asarray(verts, dtype=np.float64).reshape(-1, 3, 3)))
        return blocks
    if len(data) < 84:
        raise ValueError(f"{len(data)} bytes, shorter than the 84-byte header of a binary STL "
                         "(and not an ASCII STL: no 'solid ... facet')")
    n = struct.unpack("<I", data[80:84])[0]
    if len(data) < 84 + 50 * n:
        raise ValueError(f"the header promises {n:,} triangles ({84 + 50 * n:,} bytes), the "
                         f"file has {len(data):,} bytes")
    rec = np.frombuffer(data[84:84 + 50 * n], dtype=np.dtype(
        [("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")]), count=n)
    return [("", rec["v"].astype(np.float64))]


def _read_obj(text: str) -> FloatArray:
    """Triangles of a Wavefront OBJ (faces fan-triangulated), shape (T, 3, 3)."""
    verts: list[list[float]] = []
    tris: list[list[int]] = []
    for line in text.splitlines():
        parts = line.split()
        if not parts:
            continue
        if parts[0] == "v":
            verts.append([float(x) for x in parts[1:4]])
        elif parts[0] == "f":
            idx = [int(p.split("/")[0]) for p in parts[1:]]
            idx = [i - 1 if i > 0 else len(verts) + i for i in idx]
            tris.extend([idx[0], idx[m], idx[m + 1]] for m in range(1, len(idx) - 1))
    v = np.asarray(verts, dtype=np.float64)
    return v[np.asarray(tris, dtype=np.int64)]


def pieces_from_triangles(triangles: FloatArray, name: str, *, hull: bool = False
                          ) -> list[ConvexPiece]:
    """Convex pieces of a triangle soup: one hull per connected component (or one overall).

    Parameters
    ----------
    triangles : ndarray, shape (T, 3, 3)
        Triangles in the workpiece frame (m).
    name : str
        Prefix of the piece names (``name/0``, ``name/1``, ...).
    hull : bool, optional
        Use the convex hull of everything as a single piece.
    """
    pts = triangles.reshape(-1, 3)
    if hull:
        return [piece_from_points(pts, f"{name}/hull")]
    # Weld coincident vertices (1e-9 m grid), then split into connected components.
    keys = np.round(pts / 1e-9).astype(np.int64)
    _, inverse = np.unique(keys, axis=0, return_inverse=True)
    inverse = inverse.ravel()
    tri_idx = inverse.reshape(-1, 3)
    rows = np.concatenate([tri_idx[:, 0], tri_idx[:, 1]])
    cols = np.concatenate([tri_idx[:, 1], tri_idx[:, 2]])
    n_v = int(inverse.max()) + 1
    graph = coo_matrix((np.ones(rows.size), (rows, cols)), shape=(n_v, n_v))
    n_comp, labels = connected_components(graph, directed=False)
    welded = np.zeros((n_v, 3))
    welded[inverse] = pts
    return [piece_from_points(welded[labels == c], f"{name}/{c}") for c in range(n_comp)]


def resolve_mesh_path(mesh: str, base_dir: Path | None = None) -> Path | Traversable:
    """Find a mesh file: absolute, next to the problem file, else shipped in :data:`DATA_PACKAGE`.

    Symbolic links are followed; a candidate that exists but is not a regular file (a folder,
    ``/dev/zero``, a pipe) or is a dangling link is refused by name.

    Raises
    ------
    ShapeFileError
        When the file is in none of these places, or is not a regular file.
    """
    p = Path(mesh)
    candidates = [p] if p.is_absolute() else (
        ([base_dir / p] if base_dir is not None else []) + [p])
    for c in candidates:
        if c.is_file():
            return c
        if c.exists():
            raise ShapeFileError(f"Expected mesh {mesh!r} to be a regular file, got "
                                 f"{'a folder' if c.is_dir() else 'a special file'} at "
                                 f"{c.resolve()}; fix the workpiece's 'mesh' key")
        if c.is_symlink():
            raise ShapeFileError(f"Expected mesh {mesh!r} to be a file, got a symbolic link "
                                 f"to {os.readlink(c)!r}, which does not exist")
    shipped = resources.files(DATA_PACKAGE) / p.name
    if shipped.is_file():
        return shipped
    raise ShapeFileError(
        f"Expected mesh file {mesh!r} next to the problem file"
        f"{'' if base_dir is None else f' ({base_dir})'} or shipped in {DATA_PACKAGE}, "
        "found neither; fix the workpiece's 'mesh' key")


def _mesh_bytes(path: Path | Traversable, mesh: str) -> bytes:
    """The bytes of a mesh file, refused by size before reading (the layout file limit)."""
    from .reading import read_capped

    if isinstance(path, Path):
        try:
            return read_capped(path, "mesh file")
        except LayoutError as exc:
            raise ShapeFileError(f"mesh {mesh!r}: {exc}") from None
    return path.read_bytes()   # shipped with the package


def load_mesh_pieces(mesh: str, name: str, *, base_dir: Path | None = None, hull: bool = False
                     ) -> list[ConvexPiece]:
    """Convex pieces of a mesh file (.stl or .obj) in the workpiece frame (metres).

    Raises
    ------
    ShapeFileError
        Missing, too large, empty, garbage, a binary STL whose header lies about its size,
        vertices that are not finite or beyond +-MAX_LENGTH m, or flat pieces.
    """
    from .reading import MAX_LENGTH

    suffix = Path(str(mesh)).suffix.lower()
    if suffix not in (".stl", ".obj"):
        raise ShapeFileError(f"Expected a mesh ending .stl or .obj, got {mesh!r}")
    data = _mesh_bytes(resolve_mesh_path(mesh, base_dir), mesh)
    try:
        if suffix == ".stl":
            blocks = _read_stl(data)
        else:
            blocks = [("", _read_obj(data.decode("utf-8", errors="replace")))]
    except (ValueError, IndexError, struct.error) as exc:
        raise ShapeFileError(f"Expected a valid {suffix[1:].upper()} mesh in {mesh!r}, got an "
                             f"unreadable file ({str(exc)[:100]})") from None
    blocks = [(label, b) for label, b in blocks if b.ndim == 3 and b.shape[0] > 0]
    if not blocks:
        raise ShapeFileError(f"Expected triangles in mesh {mesh!r}, found none")
    for _, b in blocks:
        if not np.all(np.isfinite(b)) or float(np.max(np.abs(b))) > MAX_LENGTH:
            raise ShapeFileError(f"Expected mesh {mesh!r} vertices finite and within "
                                 f"+-{MAX_LENGTH:g} m, got values up to "
                                 f"{float(np.nanmax(np.abs(b))):g}; mesh files are in metres")
    if hull:
        return [piece_from_points(np.vstack([b.reshape(-1, 3) for _, b in blocks]),
                                  f"{name}/hull")]
    if len(blocks) > 1:
        # A multi-solid ASCII STL: every solid is one convex piece (hull of its triangles).
        return [piece_from_points(b.reshape(-1, 3), label or f"{name}/{k}")
                for k, (label, b) in enumerate(blocks)]
    return pieces_from_triangles(blocks[0][1], name)


def stl_bytes_from_pieces(pieces: list[ConvexPiece]) -> bytes:
    """An ASCII STL with one ``solid`` block per piece, named after it (inverse of the loader)."""
    lines = []
    for piece in pieces:
        label = piece.name.replace(" ", "_")
        lines.append(f"solid {label}")
        for f in piece.faces:
            a, b, c = piece.vertices[f]
            n = np.cross(b - a, c - a)
            n = n / (np.linalg.norm(n) or 1.0)
            lines.append(f"  facet normal {n[0]:.6e} {n[1]:.6e} {n[2]:.6e}")
            lines.append("    outer loop")
            lines.extend(f"      vertex {v[0]:.9e} {v[1]:.9e} {v[2]:.9e}" for v in (a, b, c))
            lines.append("    endloop")
            lines.append("  endfacet")
        lines.append(f"endsolid {label}")
    return ("\n".join(lines) + "\n").encode("ascii")


def pieces_from_workpiece(spec: Any) -> list[ConvexPiece]:
    """Collision pieces of a workpiece of the problem file, in the workpiece frame.

    Parameters
    ----------
    spec : WorkpieceSpec
        Reads ``mesh`` (a path; when missing there, the file of the same name shipped in
        :data:`DATA_PACKAGE`; one convex piece per connected component) and ``boxes``
        (``pose`` [x, y, z, a, b, g] and ``size`` [sx, sy, sz] in the workpiece frame).

    Returns
    -------
    pieces : list of ConvexPiece
        Empty when the workpiece has no collision geometry.
    """
    out: list[ConvexPiece] = []
    if spec.mesh is not None:
        out += load_mesh_pieces(str(spec.mesh), spec.name)
    for m, box in enumerate(spec.boxes):
        T = transform_from_euler_pose(box.pose)
        out.append(piece_from_points(box_vertices(box.size, T), f"{spec.name}/box{m + 1}"))
    return out


def transform_from_euler_pose(pose: ArrayLike) -> FloatArray:
    """4x4 transform of an Euler pose [x, y, z, a, b, g], R = Rx(a) Ry(b) Rz(g) (A.4)."""
    p = np.asarray(pose, dtype=np.float64)
    if p.shape != (6,) or not np.all(np.isfinite(p)):
        raise ShapeFileError(f"Expected a pose [x, y, z, a, b, g], got {pose!r}")
    return transform_from_pose(p)
