"""The layout problem file (YAML) and its validated in-memory form (thesis 3.1.2-3.1.4).

Keys (see issue 3; every key not marked *required* is optional)::

    hexapod:            # shared geometry (sim.hexapod.HexapodGeometry fields); ASSUMED defaults
      base_joints: [[x, y, z], ...]     # 6 rows, base frame
      top_joints: [[x, y, z], ...]      # 6 rows, top-plate frame
      leg_length: [0.20, 0.32]
      base_joint_angle: [0.0, 0.698]
      top_joint_angle: [0.0, 0.698]
      neutral_height: 0.25
      max_top_rotation: 0.5236
      centering: [0, 0, 0.03, 0, 0, 0]  # C_i on the top plate
    hexapods:           # required, N >= 1; an entry may override any `hexapod` key
      - name: H1                                       # required, unique
        base_bounds: {x: [lo, hi], ..., g: [lo, hi]}  # (3.19); missing axis = free
        base_guess: [x, y, z, a, b, g]                # optional initial guess
    workpieces:         # required, M >= 1
      - name: X07                                      # required, unique
        desired_pose: [x, y, z, a, b, g]              # W0_j (3.13), required
        anchors: [{pose: [...], conical: true}, ...]  # A_ij, one per hexapod in order, required
        pose_bounds: {x: [lo, hi], ...}               # (3.20)
        theta_bounds: [lo, hi]                        # (3.21), default [-pi, pi]
        initial_pose: [...]                           # default: desired_pose
        mesh: x07.stl                                 # relative to the problem file
        boxes: [{pose: [...], size: [sx, sy, sz]}]    # convex collision pieces, workpiece frame
    weights: {orientation: 0.1, workpiece: 1.0}        # lambda_r, lambda_o (3.15)
    constraints: {min_base_distance: 0.28, collisions: {min_distance: 0.001, ...}}
    solver: {starts: 1, seed: 0, max_iterations: 500, time_limit: 600}  # time_limit in s

Limits (:mod:`sim.layout.reading`, each with a ``CELL_LAYOUT_MAX_*`` variable to raise it):
at most 200 workpieces, 24 hexapods, 1000 starts, 100000 iterations, a time limit of one
day, a 16 MiB file; positions and sizes within +-100 m, angles within +-100 rad.

Poses are [x, y, z, a, b, g] (m, rad) with R = Rx(a) Ry(b) Rz(g) (A.4). Malformed input raises
:class:`~sim.layout.errors.ProblemError` with one line naming the key.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray

from engine.errors import excerpt
from sim.hexapod import GeometryError, HexapodGeometry

from ._parse import (
    AXES,
    fail,
    parse_bounds,
    parse_integer,
    parse_interval,
    parse_length,
    parse_mapping,
    parse_number,
    parse_numbers,
    parse_pose,
)
from .errors import ProblemError
from .reading import LIMIT_VARS, MAX_LENGTH, LayoutLimits, layout_limits, read_yaml

#: Default wall-clock limit of one solve (s), ``solver.time_limit``.
DEFAULT_TIME_LIMIT = 600.0
#: Largest weight of the criterion (3.15).
MAX_WEIGHT = 1e6
#: Longest ``name`` / ``description`` of a problem (characters).
MAX_TEXT = 10_000

FloatArray = NDArray[np.float64]

_TOP_KEYS = {"hexapod", "hexapods", "workpieces", "weights", "constraints", "solver", "name",
             "description", "generator"}
_HEXAPOD_KEYS = {"name", "base_bounds", "base_guess"}
_WORKPIECE_KEYS = {"name", "desired_pose", "anchors", "pose_bounds", "theta_bounds",
                   "initial_pose", "mesh", "boxes"}


@dataclass(frozen=True, eq=False)
class Anchor:
    """Anchor point A_ij of a workpiece (3.9): pose in the workpiece frame, cone flag (3.8)."""

    pose: FloatArray
    conical: bool = True


@dataclass(frozen=True, eq=False)
class Box:
    """A convex collision piece of a workpiece: box of edge lengths ``size`` (m) at ``pose``."""

    pose: FloatArray
    size: FloatArray


@dataclass(frozen=True, eq=False)
class HexapodSpec:
    """One hexapod: geometry, base bounds (2, 6) [lower; upper] (+-inf = free) (3.19)."""

    name: str
    geometry: HexapodGeometry
    base_bounds: FloatArray
    base_guess: FloatArray | None = None


@dataclass(frozen=True, eq=False)
class WorkpieceSpec:
    """One workpiece: W0_j (3.13), anchors A_ij, bounds (3.20), (3.21) and collision shape."""

    name: str
    desired_pose: FloatArray
    anchors: tuple[Anchor, ...]
    pose_bounds: FloatArray
    theta_bounds: tuple[float, float] = (-float(np.pi), float(np.pi))
    initial_pose: FloatArray | None = None
    mesh: Path | None = None
    boxes: tuple[Box, ...] = ()


@dataclass(frozen=True, eq=False)
class LayoutProblem:
    """A validated layout problem (3.17) with its extra constraints (3.18)-(3.22).

    Attributes
    ----------
    hexapods : tuple of HexapodSpec, length N
    workpieces : tuple of WorkpieceSpec, length M; ``workpieces[j].anchors[i]`` meets hexapod i
    orientation_weight : float
        lambda_r of (3.15).
    workpiece_weight : float
        lambda_o of (3.15).
    min_base_distance : float or None
        a_h of (3.18) (m); ``None`` leaves (3.18) out.
    collisions : dict or None
        The ``constraints.collisions`` mapping as given (``min_distance`` validated), for
        :mod:`sim.layout.collisions`.
    starts, seed, max_iterations : int
        Solver settings (multi-start count, seed of its rng, IPOPT iteration limit).
    time_limit : float
        Wall-clock limit of one solve (s): IPOPT stops there and the solve reports status
        ``time_limit`` with the best layout found so far.
    source : Path or None
        The file it was read from.
    """

    hexapods: tuple[HexapodSpec, ...]
    workpieces: tuple[WorkpieceSpec, ...]
    orientation_weight: float = 0.1
    workpiece_weight: float = 1.0
    min_base_distance: float | None = None
    collisions: dict[str, Any] | None = None
    starts: int = 1
    seed: int = 0
    max_iterations: int = 500
    time_limit: float = DEFAULT_TIME_LIMIT
    source: Path | None = None
    raw: dict[str, Any] = field(default_factory=dict)

    @property
    def n_hexapods(self) -> int:
        """N."""
        return len(self.hexapods)

    @property
    def n_workpieces(self) -> int:
        """M."""
        return len(self.workpieces)


def _geometry(shared: dict[str, Any], override: dict[str, Any], key: str) -> HexapodGeometry:
    merged = {**shared, **override}
    try:
        return HexapodGeometry.from_dict(merged)
    except GeometryError as exc:
        raise fail(key, str(exc)) from None
    except TypeError as exc:
        raise fail(key, f"malformed hexapod geometry: {exc}") from None


def _names(items: list[Any], key: str) -> None:
    seen: set[str] = set()
    for k, item in enumerate(items):
        name = item.get("name") if isinstance(item, dict) else None
        if not isinstance(name, str) or not name:
            raise fail(f"{key}[{k}].name", f"expected a non-empty string, got {excerpt(name)}")
        if name in seen:
            raise fail(f"{key}[{k}].name", f"duplicate name {excerpt(name)}; names must be unique")
        seen.add(name)


def _raise_with(limit: str) -> str:
    return f"raise the limit with ${LIMIT_VARS[limit]} if that is meant"


def _count(items: list[Any], key: str, limit: str, limits: LayoutLimits) -> None:
    most = getattr(limits, limit)
    if len(items) > most:
        raise fail(key, f"expected at most {most:,} entries, got {len(items):,}; split the "
                        f"problem or {_raise_with(limit)}")


def problem_from_dict(d: Any, source: Path | None = None,
                      limits: LayoutLimits | None = None) -> LayoutProblem:
    """Validate a parsed problem mapping (see the module docstring for the keys).

    Parameters
    ----------
    d : Any
        The parsed file.
    source : Path, optional
        The file (resolves relative mesh paths).
    limits : LayoutLimits, optional
        Sizes allowed (default :func:`sim.layout.reading.layout_limits`).

    Raises
    ------
    ProblemError
        One line naming the first malformed key.
    """
    lim = layout_limits() if limits is None else limits
    d = parse_mapping(d, "problem", _TOP_KEYS)
    for key in ("name", "description"):
        text = d.get(key)
        if text is not None and (not isinstance(text, str) or len(text) > MAX_TEXT):
            raise fail(key, f"expected text of at most {MAX_TEXT:,} characters, got "
                            f"{type(text).__name__} {excerpt(text)}")
    geometry_keys = set(HexapodGeometry.__dataclass_fields__)
    shared = dict(parse_mapping(d.get("hexapod", {}) or {}, "hexapod", geometry_keys))
    hexapods_in = d.get("hexapods")
    if not isinstance(hexapods_in, list) or not hexapods_in:
        raise fail("hexapods", f"expected a non-empty list of hexapods, got {excerpt(hexapods_in)}")
    _count(hexapods_in, "hexapods", "max_hexapods", lim)
    _names(hexapods_in, "hexapods")
    shared_geometry = _geometry(shared, {}, "hexapod")
    hexapods = []
    for i, h in enumerate(hexapods_in):
        key = f"hexapods[{i}]"
        h = parse_mapping(h, key, _HEXAPOD_KEYS | geometry_keys)
        override = {k: v for k, v in h.items() if k in geometry_keys}
        guess = h.get("base_guess")
        hexapods.append(HexapodSpec(
            name=h["name"],
            geometry=_geometry(shared, override, key) if override else shared_geometry,
            base_bounds=parse_bounds(h.get("base_bounds"), f"{key}.base_bounds"),
            base_guess=None if guess is None else parse_pose(guess, f"{key}.base_guess")))
    n = len(hexapods)
    workpieces_in = d.get("workpieces")
    if not isinstance(workpieces_in, list) or not workpieces_in:
        raise fail("workpieces",
                    f"expected a non-empty list of workpieces, got {excerpt(workpieces_in)}")
    _count(workpieces_in, "workpieces", "max_workpieces", lim)
    _names(workpieces_in, "workpieces")
    base_dir = source.parent if source is not None else None
    workpieces = [_workpiece(w, f"workpieces[{j}]", n, base_dir)
                  for j, w in enumerate(workpieces_in)]

    weights = parse_mapping(d.get("weights", {}) or {}, "weights", {"orientation", "workpiece"})
    lam_r = parse_number(weights.get("orientation", 0.1), "weights.orientation", minimum=0.0,
                         limit=MAX_WEIGHT)
    lam_o = parse_number(weights.get("workpiece", 1.0), "weights.workpiece", minimum=0.0,
                         limit=MAX_WEIGHT)
    cons = parse_mapping(d.get("constraints", {}) or {}, "constraints",
                    {"min_base_distance", "collisions"})
    a_h = cons.get("min_base_distance")
    min_base = None if a_h is None else parse_length(a_h, "constraints.min_base_distance",
                                                     minimum=0.0)
    coll = cons.get("collisions")
    if coll is not None:
        coll = dict(parse_mapping(coll, "constraints.collisions"))
        coll["min_distance"] = parse_length(coll.get("min_distance", 0.001),
                                            "constraints.collisions.min_distance", minimum=0.0)
    solver = parse_mapping(d.get("solver", {}) or {}, "solver",
                      {"starts", "seed", "max_iterations", "time_limit"})
    time_limit = parse_number(solver.get("time_limit", DEFAULT_TIME_LIMIT), "solver.time_limit",
                              minimum=0.0, strict=True)
    if time_limit > lim.max_time_limit:
        raise fail("solver.time_limit", f"expected at most {lim.max_time_limit:g} s, got "
                                        f"{time_limit:g}; {_raise_with('max_time_limit')}")
    return LayoutProblem(
        hexapods=tuple(hexapods), workpieces=tuple(workpieces), orientation_weight=lam_r,
        workpiece_weight=lam_o, min_base_distance=min_base, collisions=coll,
        starts=parse_integer(solver.get("starts", 1), "solver.starts", 1, lim.max_starts,
                             _raise_with("max_starts")),
        seed=parse_integer(solver.get("seed", 0), "solver.seed", 0, 2**32 - 1),
        max_iterations=parse_integer(solver.get("max_iterations", 500), "solver.max_iterations",
                                     1, lim.max_iterations, _raise_with("max_iterations")),
        time_limit=time_limit, source=source, raw=d)


def with_time_limit(problem: LayoutProblem, seconds: float,
                    limits: LayoutLimits | None = None) -> LayoutProblem:
    """``problem`` with ``solver.time_limit`` replaced (``--time-limit``).

    Raises
    ------
    ProblemError
        Unless 0 < seconds <= max_time_limit.
    """
    lim = layout_limits() if limits is None else limits
    t = parse_number(seconds, "--time-limit", minimum=0.0, strict=True)
    if t > lim.max_time_limit:
        raise ProblemError(f"--time-limit: expected at most {lim.max_time_limit:g} s, got "
                           f"{t:g}; {_raise_with('max_time_limit')}")
    raw = {**problem.raw, "solver": {**(problem.raw.get("solver") or {}), "time_limit": t}}
    return replace(problem, time_limit=t, raw=raw)


def check_starts(starts: int | None, limits: LayoutLimits | None = None) -> None:
    """Refuse a ``--starts`` outside [1, max_starts] (ProblemError, one line)."""
    if starts is None:
        return
    lim = layout_limits() if limits is None else limits
    if isinstance(starts, bool) or not isinstance(starts, int) or starts < 1:
        raise ProblemError(f"Expected --starts >= 1, got {excerpt(starts)}")
    if starts > lim.max_starts:
        raise ProblemError(f"Expected --starts <= {lim.max_starts:,}, got {starts:,}; "
                           f"{_raise_with('max_starts')}")


def _workpiece(w: Any, key: str, n: int, base_dir: Path | None) -> WorkpieceSpec:
    w = parse_mapping(w, key, _WORKPIECE_KEYS)
    if "desired_pose" not in w:
        raise fail(f"{key}.desired_pose", "missing; expected [x, y, z, a, b, g]")
    anchors_in = w.get("anchors")
    if not isinstance(anchors_in, list) or len(anchors_in) != n:
        got = f"{len(anchors_in)} anchors" if isinstance(anchors_in, list) else repr(anchors_in)
        raise fail(f"{key}.anchors", f"expected one anchor per hexapod ({n}), got {got}")
    anchors = []
    for i, a in enumerate(anchors_in):
        akey = f"{key}.anchors[{i}]"
        a = parse_mapping(a, akey, {"pose", "conical"})
        if "pose" not in a:
            raise fail(f"{akey}.pose", "missing; expected [x, y, z, a, b, g]")
        conical = a.get("conical", True)
        if not isinstance(conical, bool):
            raise fail(f"{akey}.conical", f"expected true or false, got {excerpt(conical)}")
        anchors.append(Anchor(parse_pose(a["pose"], f"{akey}.pose"), conical))
    boxes_in = w.get("boxes", []) or []
    if not isinstance(boxes_in, list):
        raise fail(f"{key}.boxes", f"expected a list of boxes, got {excerpt(boxes_in)}")
    boxes = []
    for k, b in enumerate(boxes_in):
        bkey = f"{key}.boxes[{k}]"
        b = parse_mapping(b, bkey, {"pose", "size"})
        size = parse_numbers(b.get("size"), f"{bkey}.size", 3, "[sx, sy, sz] (m)",
                             ((MAX_LENGTH, "m"),) * 3)
        if np.any(size <= 0.0):
            raise fail(f"{bkey}.size", f"expected positive edge lengths, got {size.tolist()}")
        boxes.append(Box(parse_pose(b.get("pose", [0.0] * 6), f"{bkey}.pose"), size))
    mesh = w.get("mesh")
    if mesh is not None and not isinstance(mesh, str):
        raise fail(f"{key}.mesh", f"expected a file name, got {excerpt(mesh)}")
    mesh_path = None if mesh is None else (Path(mesh) if base_dir is None or Path(mesh)
                                           .is_absolute() else base_dir / mesh)
    theta = w.get("theta_bounds")
    init = w.get("initial_pose")
    return WorkpieceSpec(
        name=w["name"], desired_pose=parse_pose(w["desired_pose"], f"{key}.desired_pose"),
        anchors=tuple(anchors),
        pose_bounds=parse_bounds(w.get("pose_bounds"), f"{key}.pose_bounds"),
        theta_bounds=(-float(np.pi), float(np.pi)) if theta is None
        else parse_interval(theta, f"{key}.theta_bounds"),
        initial_pose=None if init is None else parse_pose(init, f"{key}.initial_pose"),
        mesh=mesh_path, boxes=tuple(boxes))


def problem_from_doc(doc: dict[str, Any]) -> LayoutProblem:
    """The problem of a document ``{"problem": mapping, "source": path or None}`` (how a
    problem travels in job parameters and pool tasks; ``source`` resolves relative mesh
    paths)."""
    source = doc.get("source")
    return problem_from_dict(doc["problem"], source=Path(source) if source else None)


def load_problem(path: str | Path) -> LayoutProblem:
    """Read and validate a YAML problem file.

    Raises
    ------
    ProblemError
        When the file cannot be read, is too large, is not UTF-8 YAML (or has duplicate
        keys, or aliases that expand too far: :func:`sim.layout.reading.read_yaml`), or a key
        is malformed.
    """
    p = Path(path)
    return problem_from_dict(read_yaml(p, "problem file"), source=p)


def _bounds_to_dict(b: FloatArray) -> dict[str, list[float]]:
    return {axis: [float(b[0, k]), float(b[1, k])] for k, axis in enumerate(AXES)
            if np.isfinite(b[0, k]) or np.isfinite(b[1, k])}


def problem_to_dict(problem: LayoutProblem) -> dict[str, Any]:
    """Plain mapping that :func:`problem_from_dict` reads back to an equal problem.

    Every hexapod's geometry is written out in full under ``hexapod`` when all are equal,
    per entry otherwise.
    """
    geoms = [h.geometry.to_dict() for h in problem.hexapods]
    shared = geoms[0] if all(g == geoms[0] for g in geoms) else {}
    hexapods = []
    for h, g in zip(problem.hexapods, geoms, strict=True):
        entry: dict[str, Any] = {"name": h.name}
        if not shared:
            entry.update(g)
        bounds = _bounds_to_dict(h.base_bounds)
        if bounds:
            entry["base_bounds"] = bounds
        if h.base_guess is not None:
            entry["base_guess"] = h.base_guess.tolist()
        hexapods.append(entry)
    workpieces = []
    for w in problem.workpieces:
        wd: dict[str, Any] = {
            "name": w.name, "desired_pose": w.desired_pose.tolist(),
            "anchors": [{"pose": a.pose.tolist(), "conical": a.conical} for a in w.anchors]}
        bounds = _bounds_to_dict(w.pose_bounds)
        if bounds:
            wd["pose_bounds"] = bounds
        if w.theta_bounds != (-float(np.pi), float(np.pi)):
            wd["theta_bounds"] = list(w.theta_bounds)
        if w.initial_pose is not None:
            wd["initial_pose"] = w.initial_pose.tolist()
        if w.mesh is not None:
            wd["mesh"] = str(w.mesh)
        if w.boxes:
            wd["boxes"] = [{"pose": b.pose.tolist(), "size": b.size.tolist()} for b in w.boxes]
        workpieces.append(wd)
    out: dict[str, Any] = {}
    for key in ("name", "description", "generator"):
        if key in problem.raw:
            out[key] = problem.raw[key]
    if shared:
        out["hexapod"] = shared
    out["hexapods"] = hexapods
    out["workpieces"] = workpieces
    out["weights"] = {"orientation": problem.orientation_weight,
                      "workpiece": problem.workpiece_weight}
    cons: dict[str, Any] = {}
    if problem.min_base_distance is not None:
        cons["min_base_distance"] = problem.min_base_distance
    if problem.collisions is not None:
        cons["collisions"] = dict(problem.collisions)
    if cons:
        out["constraints"] = cons
    out["solver"] = {"starts": problem.starts, "seed": problem.seed,
                     "max_iterations": problem.max_iterations, "time_limit": problem.time_limit}
    return out


def problem_to_yaml(problem: LayoutProblem) -> str:
    """YAML text of :func:`problem_to_dict` (flow style for number lists)."""
    return yaml.safe_dump(problem_to_dict(problem), sort_keys=False, default_flow_style=None,
                          width=100)
