"""The layout solution and its JSON form (issue 3, "Solution (JSON)").

JSON keys: ``status`` (``optimal`` | ``infeasible`` | ``iteration_limit``), ``objective``
((3.15), exact rotation log), ``iterations``, ``build_seconds``, ``solve_seconds``,
``hexapods[i]`` = ``{name, base}``, ``workpieces[j]`` = ``{name, pose, theta[i],
top_plates[i]}`` (T_ij as an Euler pose in base i's frame), ``margins`` (smallest slack per
constraint group, >= 0 when satisfied), ``max_violation``, ``binding`` (named violated or
binding constraints of infeasible runs), ``starts`` (per-start status and objective),
``solver_status`` (IPOPT's return status of the chosen start), ``min_clearance`` (exact
collision clearance when collisions were checked, else null) and ``extra``.

Status ``time_limit``: the solve stopped at ``solver.time_limit``; the layout is the best
found until then (``extra["time_limit"]`` says how far it got).

A solution file is read through :func:`sim.layout.reading.read_json` (size cap, UTF-8) and
its numbers are held to the physical ranges of :mod:`sim.layout.reading` (positions within
+-100 m, angles within +-100 rad) before any of them reaches FCL.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from engine.errors import excerpt

from .errors import ProblemError
from .reading import MAX_ANGLE, MAX_LENGTH, read_json

FloatArray = NDArray[np.float64]
#: Largest margin violation (m or rad) of a valid layout (the optimiser's default tolerance).
FEASIBILITY_TOL = 1e-8
Status = Literal["optimal", "infeasible", "iteration_limit", "time_limit"]
STATUSES = ("optimal", "infeasible", "iteration_limit", "time_limit")


@dataclass(eq=False)
class LayoutSolution:
    """Result of :func:`sim.layout.optimise.optimise`.

    Attributes
    ----------
    status : {"optimal", "infeasible", "iteration_limit", "time_limit"}
    objective : float
        Criterion (3.15) at the returned point, exact rotation logarithm.
    iterations : int
        IPOPT iterations of the chosen start (sum over all starts in ``starts``).
    build_seconds, solve_seconds : float
        Wall time to build the CasADi programme and to solve it (all starts, plus the
        elastic re-solve of infeasible runs).
    hexapod_names, workpiece_names : list of str
    bases : ndarray, shape (N, 6)
        p_b,i, world frame.
    workpieces : ndarray, shape (M, 6)
        p_w,j, world frame.
    theta : ndarray, shape (M, N)
        theta_ij (rad), ``theta[j, i]``.
    top_plates : ndarray, shape (M, N, 6)
        T_ij as Euler poses in the frame of base i.
    margins : dict of str to float
        Smallest slack per constraint group (m or rad).
    max_violation : float
        max(0, -min margin).
    binding : list of dict
        For infeasible runs: ``{hexapod, workpiece, leg, limit, value, bound, excess}``.
    """

    status: Status
    objective: float
    iterations: int
    build_seconds: float
    solve_seconds: float
    hexapod_names: list[str]
    workpiece_names: list[str]
    bases: FloatArray
    workpieces: FloatArray
    theta: FloatArray
    top_plates: FloatArray
    margins: dict[str, float]
    max_violation: float
    binding: list[dict[str, Any]] = field(default_factory=list)
    starts: list[dict[str, Any]] = field(default_factory=list)
    solver_status: str = ""
    min_clearance: float | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def valid(self) -> bool:
        """True when the layout is optimal and every margin holds to :data:`FEASIBILITY_TOL`."""
        return self.status == "optimal" and self.max_violation <= FEASIBILITY_TOL

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON types; :meth:`from_dict` round-trips exactly."""
        return {
            "status": self.status, "objective": self.objective, "iterations": self.iterations,
            "build_seconds": self.build_seconds, "solve_seconds": self.solve_seconds,
            "hexapods": [{"name": n, "base": self.bases[i].tolist()}
                         for i, n in enumerate(self.hexapod_names)],
            "workpieces": [{"name": n, "pose": self.workpieces[j].tolist(),
                            "theta": self.theta[j].tolist(),
                            "top_plates": self.top_plates[j].tolist()}
                           for j, n in enumerate(self.workpiece_names)],
            "margins": dict(self.margins), "max_violation": self.max_violation,
            "binding": list(self.binding), "starts": list(self.starts),
            "solver_status": self.solver_status, "min_clearance": self.min_clearance,
            "extra": dict(self.extra),
        }

    @classmethod
    def from_dict(cls, d: Any) -> LayoutSolution:
        """Read a solution mapping.

        Raises
        ------
        ProblemError
            One line naming the malformed key.
        """
        if not isinstance(d, dict):
            raise ProblemError(f"solution: expected a JSON object, got {type(d).__name__}")
        for key in ("status", "hexapods", "workpieces"):
            if key not in d:
                raise ProblemError(f"solution.{key}: missing")
        if d["status"] not in STATUSES:
            raise ProblemError(f"solution.status: expected one of {list(STATUSES)}, "
                               f"got {excerpt(d['status'])}")
        try:
            hexapods, workpieces = d["hexapods"], d["workpieces"]
            bases = np.array([h["base"] for h in hexapods], dtype=np.float64).reshape(-1, 6)
            poses = np.array([w["pose"] for w in workpieces], dtype=np.float64).reshape(-1, 6)
            n = len(hexapods)
            theta = np.array([w["theta"] for w in workpieces], dtype=np.float64).reshape(-1, n)
            tops = np.array([w["top_plates"] for w in workpieces],
                            dtype=np.float64).reshape(-1, n, 6)
            names_h = [str(h["name"]) for h in hexapods]
            names_w = [str(w["name"]) for w in workpieces]
        except (KeyError, TypeError, ValueError, OverflowError) as exc:
            raise ProblemError(f"solution.hexapods/workpieces: malformed entry "
                               f"({str(exc)[:80]}); expected base (6), pose (6), theta (N), "
                               "top_plates (N x 6)") from None
        _in_range(bases, "hexapods[].base")
        _in_range(poses, "workpieces[].pose")
        _in_range(tops, "workpieces[].top_plates")
        _in_range(theta[..., None], "workpieces[].theta")
        try:
            margins = {str(k): float(v) for k, v in _mapping(d.get("margins"), "margins")
                       .items()}
            return cls(
                status=d["status"], objective=float(d.get("objective", float("nan"))),
                iterations=int(d.get("iterations", 0)),
                build_seconds=float(d.get("build_seconds", 0.0)),
                solve_seconds=float(d.get("solve_seconds", 0.0)),
                hexapod_names=names_h, workpiece_names=names_w, bases=bases, workpieces=poses,
                theta=theta, top_plates=tops, margins=margins,
                max_violation=float(d.get("max_violation", 0.0)),
                binding=list(d.get("binding") or []), starts=list(d.get("starts") or []),
                solver_status=str(d.get("solver_status", "")),
                min_clearance=None if d.get("min_clearance") is None
                else float(d["min_clearance"]),
                extra=dict(_mapping(d.get("extra"), "extra")))
        except (TypeError, ValueError, OverflowError) as exc:
            raise ProblemError(f"solution: malformed figure ({str(exc)[:80]}); expected "
                               "numbers for objective, iterations, seconds, margins and "
                               "max_violation") from None

    def to_json(self) -> str:
        """Indented JSON text (non-finite floats written as null)."""
        return json.dumps(_finite(self.to_dict()), indent=2)


def _mapping(value: Any, key: str) -> dict[Any, Any]:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ProblemError(f"solution.{key}: expected a JSON object, got "
                           f"{type(value).__name__}")
    return value


def _in_range(values: FloatArray, key: str) -> None:
    """Refuse non-finite values, positions beyond MAX_LENGTH m and angles beyond MAX_ANGLE rad
    (columns 0-2 of a pose are positions, 3-5 angles; a single column is an angle)."""
    if values.size == 0:
        return
    flat = values.reshape(-1, values.shape[-1])
    if not np.all(np.isfinite(flat)):
        raise ProblemError(f"solution.{key}: expected finite numbers, got NaN or infinity")
    parts: tuple[tuple[FloatArray, float, str], ...]
    if flat.shape[1] == 6:
        parts = ((flat[:, :3], MAX_LENGTH, "m"), (flat[:, 3:], MAX_ANGLE, "rad"))
    else:
        parts = ((flat, MAX_ANGLE, "rad"),)
    for block, limit, unit in parts:
        worst = float(np.max(np.abs(block)))
        if worst > limit:
            raise ProblemError(f"solution.{key}: expected values within +-{limit:g} {unit}, "
                               f"got {worst:g}; this is not a layout of a robot cell")


def _finite(x: Any) -> Any:
    if isinstance(x, float):
        return x if np.isfinite(x) else None
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_finite(v) for v in x]
    return x


def load_solution(path: str | Path) -> LayoutSolution:
    """Read a solution JSON file.

    Raises
    ------
    ProblemError
        When the file cannot be read, is too large, is not UTF-8 JSON, or a key is malformed
        or out of range.
    """
    return LayoutSolution.from_dict(read_json(Path(path), "solution file"))
