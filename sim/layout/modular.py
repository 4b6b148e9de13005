"""The modular test workpiece of thesis 4.2 (Fig. 4.4) as a problem generator.

A hexagonal main plate with six extension arms a-f, one per edge, each mountable facing up or
down; the anchor point A_ij is the hole at the arm tip. All dimensions are **ASSUMED** (none are
published): plate circumradius 0.15 m and thickness 0.01 m; arms 0.19 m long, 0.04 m wide,
0.02 m thick, leaving the plate edge midpoints at azimuths 30, 90, ..., 330 deg (a..f); the
anchor hole sits 0.02 m from the arm end, at radius 0.30 m, on the underside of the arm (z =
+0.005 m when the arm is mounted up, on top of the plate; z = -0.025 m when mounted down). The
anchor frame has z up and x along the arm; every anchor takes a conical centring element.

The plate is exactly the union of three boxes (R x sqrt(3) R at 0, 60, 120 deg), so the
workpiece is an exact union of convex boxes for collision checks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sim.hexapod import HexapodGeometry, default_geometry

from .problem import Anchor, Box, HexapodSpec, LayoutProblem, WorkpieceSpec

FloatArray = NDArray[np.float64]

ARM_LABELS = "abcdef"
PLATE_RADIUS = 0.15
PLATE_THICKNESS = 0.01
ARM_LENGTH = 0.19
ARM_WIDTH = 0.04
ARM_THICKNESS = 0.02
ANCHOR_INSET = 0.02
_APOTHEM = PLATE_RADIUS * np.sqrt(3.0) / 2.0


@dataclass(frozen=True)
class ModularWorkpiece:
    """One assembly of the modular workpiece: which arms, each up (True) or down (False)."""

    arms: str
    up: tuple[bool, ...]

    @property
    def label(self) -> str:
        """E.g. ``"aB d"`` style: lower case = up, upper case = down, e.g. ``"aBd"``."""
        return "".join(c if u else c.upper() for c, u in zip(self.arms, self.up, strict=True))


def arm_azimuth(arm: str) -> float:
    """Azimuth of arm a..f about the plate z axis (rad)."""
    return float(np.deg2rad(30.0 + 60.0 * ARM_LABELS.index(arm)))


def anchor_pose(arm: str, up: bool) -> FloatArray:
    """Anchor pose A at the tip of an arm, workpiece frame, [x, y, z, a, b, g]."""
    phi = arm_azimuth(arm)
    r = _APOTHEM + ARM_LENGTH - ANCHOR_INSET
    z = PLATE_THICKNESS / 2.0 if up else -PLATE_THICKNESS / 2.0 - ARM_THICKNESS
    return np.array([r * np.cos(phi), r * np.sin(phi), z, 0.0, 0.0, phi])


def workpiece_boxes(piece: ModularWorkpiece) -> list[Box]:
    """Convex pieces of an assembly: three plate boxes and one box per arm, workpiece frame."""
    boxes = [Box(np.array([0.0, 0.0, 0.0, 0.0, 0.0, np.deg2rad(60.0 * k)]),
                 np.array([PLATE_RADIUS, np.sqrt(3.0) * PLATE_RADIUS, PLATE_THICKNESS]))
             for k in range(3)]
    for arm, up in zip(piece.arms, piece.up, strict=True):
        phi = arm_azimuth(arm)
        r = _APOTHEM + ARM_LENGTH / 2.0
        z = (1.0 if up else -1.0) * (PLATE_THICKNESS + ARM_THICKNESS) / 2.0
        boxes.append(Box(np.array([r * np.cos(phi), r * np.sin(phi), z, 0.0, 0.0, phi]),
                         np.array([ARM_LENGTH, ARM_WIDTH, ARM_THICKNESS])))
    return boxes


def random_workpiece(n_arms: int, rng: np.random.Generator) -> ModularWorkpiece:
    """Randomly chosen arms (in a..f order) and mounting directions (4.2.2)."""
    idx = np.sort(rng.choice(6, size=n_arms, replace=False))
    return ModularWorkpiece("".join(ARM_LABELS[k] for k in idx),
                            tuple(bool(u) for u in rng.integers(0, 2, size=n_arms)))


def modular_problem(n_workpieces: int = 3, n_hexapods: int = 4, *, seed: int = 0,
                    bases: str = "free", base_box: float | None = None,
                    min_base_distance: float | None = 0.28, height: float = 0.30,
                    geometry: HexapodGeometry | None = None,
                    pieces: list[ModularWorkpiece] | None = None) -> LayoutProblem:
    """A layout problem of M modular workpieces on N hexapods (thesis 4.2).

    Parameters
    ----------
    n_workpieces, n_hexapods : int
        M (>= 1) and N (1..6, one arm per hexapod).
    seed : int
        Seed of the arm choice (``numpy.random.default_rng(seed)``).
    bases : {"free", "planar"}
        ``"free"``: all six base coordinates free (4.2.2); ``"planar"``: z = a = b = 0 locked
        (4.4).
    base_box : float or None
        Half side of the square of base positions, |x|, |y| <= base_box (4.5).
    min_base_distance : float or None
        a_h of (3.18) (4.6).
    height : float
        z of every desired workpiece pose W0_j (m); orientation identity.
    geometry : HexapodGeometry, optional
        Hexapod geometry (ASSUMED default).
    pieces : list of ModularWorkpiece, optional
        Explicit assemblies instead of random ones.
    """
    if not 1 <= n_hexapods <= 6:
        raise ValueError(f"Expected 1 <= n_hexapods <= 6 (one arm each), got {n_hexapods}")
    if n_workpieces < 1:
        raise ValueError(f"Expected n_workpieces >= 1, got {n_workpieces}")
    if bases not in ("free", "planar"):
        raise ValueError(f"Expected bases 'free' or 'planar', got {bases!r}")
    rng = np.random.default_rng(seed)
    if pieces is None:
        pieces = [random_workpiece(n_hexapods, rng) for _ in range(n_workpieces)]
    geom = geometry or default_geometry()
    bounds = np.stack([np.full(6, -np.inf), np.full(6, np.inf)])
    if bases == "planar":
        bounds[:, 2:5] = 0.0
    if base_box is not None:
        bounds[0, :2], bounds[1, :2] = -base_box, base_box
    hexapods = tuple(HexapodSpec(f"H{i + 1}", geom, bounds.copy()) for i in range(n_hexapods))
    desired = np.array([0.0, 0.0, height, 0.0, 0.0, 0.0])
    free = np.stack([np.full(6, -np.inf), np.full(6, np.inf)])
    workpieces = tuple(
        WorkpieceSpec(f"W{j + 1}-{p.label}", desired.copy(),
                      tuple(Anchor(anchor_pose(a, u), True) for a, u in zip(p.arms, p.up,
                                                                               strict=True)),
                      free.copy(), boxes=tuple(workpiece_boxes(p)))
        for j, p in enumerate(pieces))
    raw = {"generator": {"name": "modular", "n_workpieces": n_workpieces,
                         "n_hexapods": n_hexapods, "seed": seed, "bases": bases,
                         "base_box": base_box, "min_base_distance": min_base_distance,
                         "height": height, "pieces": [p.label for p in pieces]}}
    return LayoutProblem(hexapods=hexapods, workpieces=workpieces,
                         min_base_distance=min_base_distance, seed=seed, raw=raw)
