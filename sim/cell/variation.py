"""Variation of the simulated cell for Run@Rate (thesis 4.1.3): tolerances and noise.

A real cell never assembles two headlights alike. This module names every source of spread
the simulated cell models, with its assumed magnitude, and draws one set of deviations per run
from one seeded generator (``cell run --seed N``). The deviations act on the simulated
assembly, not on the KPI numbers: the housing body stands displaced on the fixture, the
gripper holds each part a little off, the screw head seats a little higher or lower; the
measuring station (:func:`seated_reading`) then finds where the part actually sits.

Sources (``variation:`` in ``cell.yaml``; each ``{enabled: bool, ...}``; magnitudes are 1-sigma
of a normal distribution unless the key says otherwise). None of the numbers comes from the
thesis, which gives only the resulting spread (Table 4.4: sigma 0.10-0.11 mm); each is an
assumption of a typical value for the kind of equipment, stated beside it:

=====================  ===========================================================================
source                 what varies; default
=====================  ===========================================================================
placement              housing on the fixture, per run: position 0.03 mm (x, y), 0.02 mm (z),
                       orientation 0.3 mrad (about x, y, z). Assumed: locating pins with a
                       clearance fit (H7/g6 on 8 mm: 5-29 um) and a clamp that seats the part.
dimensions             height of each inserted part and of the screw boss, per part and run:
                       0.08 mm. Assumed: injection-moulded parts held to about +-0.25 mm on
                       a 10-20 mm height, taken as +-3 sigma.
calibration            error of the frames the robot knows (the calibration of thesis 3.2 by
                       latching onto couplings). ``position``: the housing's frame, per run:
                       0.03 mm per axis. Assumed: a third of the arm's stated repeatability
                       (+-0.1 mm, Panda). ``frames``: each component's nominal frame (what the
                       robot knows before it calibrates: rail, table, plates, tools, rack
                       slots, trolleys) against its true coupling, drawn once per cell from
                       the cell's seed: 0 (the installed cell matches its drawing; calibrating
                       a component replaces its frame). The only source of calibration error:
                       ``calibration.pose_noise`` of older cell.yaml files is read as
                       ``frames`` (:mod:`sim.cell.config`).
hexapod_repeatability  top-plate pose after the brakes engage, per run: 0.02 mm per axis,
                       0.2 mrad about each axis (the housing rests on the plates and takes
                       their mean error). Assumed: a passive hexapod with clamped ball joints.
grasp                  where a part sits in the fingers, per grasp: 0.15 mm across the insertion
                       axis, 0.04 mm along it; slip along it under the insertion force:
                       |N(0, 0.02 mm)|, away from the seat. Assumed: parallel gripper with
                       form-fit fingertips.
screw                  tightening torque scatter 3 % of the target (an electric screwdriver of
                       +-10 % at 3 sigma) acting through the joint stiffness and the thread
                       pitch (``pitch`` 0.7 mm, M4); head seating height 0.05 mm (washer face,
                       burr, boss flatness; assumed).
station                noise of the measuring station, per reading: 0.015 mm. Assumed: a gauge
                       that passes MSA (gauge R&R <= 10 % of the 1 mm tolerance: 6 sigma
                       <= 0.1 mm).
=====================  ===========================================================================

Insertion (:func:`seated_reading`): a part released at the taught seat pose goes in when it
meets the displaced seat within ``capture`` across the insertion axis (its chamfer, 1.0 mm;
the screw 0.5 mm; within it the chamfer centres the part). Along the axis a clipped part has
three outcomes: released short of its seat by more than ``engagement`` = 0.3 mm the clip has
not snapped and the part stands proud by the shortfall (NOK); pressed beyond the seat by more
than the gripper's ``compliance`` = 0.5 mm it is damaged (NOK); in between the clip snaps and
the part **sits on its stop**, wherever in that window the robot let go. A part can sit
neither higher nor lower than its stop once clipped, so the robot's axial error (grasp offset,
slip, the housing's displacement along the insertion) changes only whether an insertion
succeeds, never a seated part's height. Assumed: a snap hook with an inclined retaining face,
whose spring-back pulls the part onto the stop (self-seating), as on moulded headlight parts.

Why not "proud when short": an earlier model left a part exactly where it was released when
short of the seat and on the seat when beyond it. That rectifies a zero-mean axial error into
a one-sided one, max(0, -depth), and put the heat shield 0.03-0.04 mm high on average (mu 11.039
over 40 runs against the nominal 11.000), an offset nothing physical produces: a clip that has
engaged does not hold a part partway. One-sided errors remain only where physics makes them
one-sided: the slip in the fingers is always away from the seat (the insertion force pushes
the part back), and a part that did not engage can only stand proud. Both decide whether a part
clips in; one that does not is NOK with its reason, and its proud height (0.3 mm or more, more
than 3 sigma of the rest) enters the KPI's values as any measured part does on a real cell.
The seated heights are unbiased: their mean is the nominal geometry, their spread that of the
part dimensions, the housing's tilt between seat and datum and the station's noise.

The thesis measured the heat shield *below* nominal (Table 4.4: mu 10.97 against 11.00, i.e.
0.27 sigma; Cpk 1.40 < Cp 1.49 is that offset). A part on a hard stop cannot sit below it, so
the real offset is systematic and lies in the parts or the reference, not in the seating:
heat shields moulded about 0.03 mm under drawing (shrinkage), a datum surface or boss off by as
much, or the gauge's zero. The model draws zero-mean deviations and does not reproduce that
offset (its mean is the nominal); with the thesis's offset its Cpk would drop by
0.03 / (3 sigma) = about 0.1.

API
---
``DEFAULT_VARIATION``; ``parse_variation(raw) -> VariationConfig``;
``draw_run_variation(cfg, seed) -> RunVariation``; ``frame_errors(cfg, n_frames, rng)``;
``seated_reading(...) -> SeatReading``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from engine.capabilities import SeatReading
from engine.errors import BadInput
from skills.rotations import matrix_from_euler_xyz

FloatArray = NDArray[np.float64]

SourceName = Literal["placement", "dimensions", "calibration", "hexapod_repeatability",
                     "grasp", "screw", "station"]
#: Every source of variation, in the order they are drawn.
SOURCES: tuple[SourceName, ...] = ("placement", "dimensions", "calibration",
                                   "hexapod_repeatability", "grasp", "screw", "station")

#: Defaults of the ``variation:`` section of cell.yaml (metres, radians; see the module table).
DEFAULT_VARIATION: dict[str, Any] = {
    "placement": {"enabled": True, "position": [3e-5, 3e-5, 2e-5],
                  "orientation": [3e-4, 3e-4, 3e-4]},
    "dimensions": {"enabled": True, "height": 8e-5},
    "calibration": {"enabled": True, "position": 3e-5, "frames": 0.0},
    "hexapod_repeatability": {"enabled": True, "position": 2e-5, "orientation": 2e-4},
    "grasp": {"enabled": True, "lateral": 1.5e-4, "axial": 4e-5, "slip": 2e-5},
    "screw": {"enabled": True, "torque": 0.03, "seating": 5e-5, "pitch": 7e-4},
    "station": {"enabled": True, "noise": 1.5e-5},
    "insertion": {"capture": 1e-3, "screw_capture": 5e-4, "engagement": 3e-4,
                  "compliance": 5e-4, "jam_height": 1.5e-3},
}


@dataclass(frozen=True)
class InsertionLimits:
    """When an insertion succeeds (module docstring) [m]."""

    capture: float
    screw_capture: float
    engagement: float
    compliance: float
    jam_height: float


@dataclass(frozen=True)
class VariationConfig:
    """Parsed ``variation:`` section: per source whether it is on and its magnitudes."""

    enabled: dict[str, bool]
    magnitudes: dict[str, dict[str, Any]]
    insertion: InsertionLimits

    def sigma(self, source: SourceName, key: str) -> Any:
        """The magnitude ``key`` of ``source`` (0 when the source is switched off)."""
        value = self.magnitudes[source][key]
        if self.enabled[source]:
            return value
        return np.zeros(len(value)) if isinstance(value, list | tuple) else 0.0

    @property
    def off(self) -> bool:
        """No source is on: every run is the nominal assembly."""
        return not any(self.enabled.values())


def _fail(key: str, message: str) -> BadInput:
    return BadInput(f"cell.yaml: variation.{key}: {message}")


def _nonneg(value: Any, key: str, n: int | None = None) -> Any:
    if n is None:
        if isinstance(value, bool) or not isinstance(value, int | float) or \
                not math.isfinite(float(value)) or float(value) < 0.0:
            raise _fail(key, f"expected a number >= 0, got {value!r}")
        return float(value)
    if not isinstance(value, list) or len(value) != n:
        raise _fail(key, f"expected a list of {n} numbers >= 0, got {value!r}")
    return [_nonneg(v, f"{key}[{i}]") for i, v in enumerate(value)]


def parse_variation(raw: Any) -> VariationConfig:
    """Check the merged ``variation:`` mapping (defaults filled in by the caller).

    Raises
    ------
    BadInput
        One line naming the key, what was expected and what came.
    """
    if not isinstance(raw, dict):
        raise _fail("", f"expected a mapping of sources, got {raw!r}")
    unknown = sorted(set(raw) - set(SOURCES) - {"insertion"})
    if unknown:
        raise _fail(unknown[0], f"expected one of {list(SOURCES) + ['insertion']}")
    enabled: dict[str, bool] = {}
    magnitudes: dict[str, dict[str, Any]] = {}
    for source in SOURCES:
        section = raw[source]
        defaults = DEFAULT_VARIATION[source]
        if not isinstance(section, dict):
            raise _fail(source, f"expected a mapping {sorted(defaults)}, got {section!r}")
        extra = sorted(set(section) - set(defaults))
        if extra:
            raise _fail(f"{source}.{extra[0]}", f"expected one of {sorted(defaults)}")
        if not isinstance(section["enabled"], bool):
            raise _fail(f"{source}.enabled", f"expected true or false, got "
                                             f"{section['enabled']!r}")
        enabled[source] = section["enabled"]
        magnitudes[source] = {
            k: _nonneg(v, f"{source}.{k}",
                       len(defaults[k]) if isinstance(defaults[k], list) else None)
            for k, v in section.items() if k != "enabled"}
    ins = raw["insertion"]
    limits = InsertionLimits(**{k: _nonneg(ins[k], f"insertion.{k}")
                                for k in DEFAULT_VARIATION["insertion"]})
    return VariationConfig(enabled, magnitudes, limits)


def _small_transform(rng: np.random.Generator, position: Any, orientation: Any
                     ) -> FloatArray:
    """(4, 4) random small displacement: normal translation and Euler XYZ angles (A.4)."""
    T = np.eye(4)
    T[:3, :3] = matrix_from_euler_xyz(rng.normal(0.0, 1.0, 3) * np.asarray(orientation))
    T[:3, 3] = rng.normal(0.0, 1.0, 3) * np.asarray(position)
    return T


@dataclass
class RunVariation:
    """The deviations of one run, drawn from its seed (:func:`draw_run_variation`).

    Attributes
    ----------
    seed : int
        The run's seed.
    housing_delta : ndarray, shape (4, 4)
        True housing pose relative to its nominal pose, in the housing frame
        (placement, then hexapod repeatability, then calibration error).
    config : VariationConfig
    rng : numpy.random.Generator
        The run's generator, for deviations drawn as the run goes (per grasp, per part, per
        reading), in the order the run asks for them.
    """

    seed: int
    housing_delta: FloatArray
    config: VariationConfig
    rng: np.random.Generator
    dimensions_: dict[str, float] = field(default_factory=dict)

    def dimension(self, feature: str) -> float:
        """Height deviation [m] of part ``feature`` in this run (drawn once per feature)."""
        if feature not in self.dimensions_:
            self.dimensions_[feature] = float(self.rng.normal(
                0.0, self.config.sigma("dimensions", "height")))
        return self.dimensions_[feature]

    def grasp_offset(self) -> tuple[FloatArray, float]:
        """A fresh grasp: part offset in the tool frame (3,) [m] and its slip [m] (>= 0,
        along +z of the tool frame toward the flange, i.e. away from the seat)."""
        c = self.config
        lateral, axial = c.sigma("grasp", "lateral"), c.sigma("grasp", "axial")
        offset = self.rng.normal(0.0, 1.0, 3) * np.array([lateral, lateral, axial])
        slip = abs(float(self.rng.normal(0.0, c.sigma("grasp", "slip"))))
        return offset, slip

    def torque_factor(self) -> float:
        """Actual / target tightening torque of one fastening (scatter, >= 0.5)."""
        return max(0.5, 1.0 + float(self.rng.normal(0.0, self.config.sigma("screw", "torque"))))

    def screw_seating(self) -> float:
        """Head seating height deviation [m] of one screw."""
        return float(self.rng.normal(0.0, self.config.sigma("screw", "seating")))

    def station_noise(self) -> float:
        """Noise [m] of one station reading."""
        return float(self.rng.normal(0.0, self.config.sigma("station", "noise")))

    def summary(self) -> dict[str, Any]:
        """Plain JSON numbers for the journal: the seed and the housing's displacement."""
        d = self.housing_delta
        return {"seed": self.seed, "housing_offset_mm": [round(float(v) * 1e3, 6)
                                                         for v in d[:3, 3]],
                "sources_on": [s for s in SOURCES if self.config.enabled[s]]}


def draw_run_variation(cfg: VariationConfig, seed: int) -> RunVariation:
    """The run's deviations from ``seed``: the housing displacement at once, the rest lazily.

    Parameters
    ----------
    cfg : VariationConfig
    seed : int
        The run's seed; the same seed and the same run give the same deviations.
    """
    rng = np.random.default_rng(seed)
    delta = _small_transform(rng, cfg.sigma("placement", "position"),
                             cfg.sigma("placement", "orientation"))
    hexa = _small_transform(rng, [cfg.sigma("hexapod_repeatability", "position")] * 3,
                            [cfg.sigma("hexapod_repeatability", "orientation")] * 3)
    calib = _small_transform(rng, [cfg.sigma("calibration", "position")] * 3, [0.0] * 3)
    return RunVariation(int(seed), delta @ hexa @ calib, cfg, rng)


def frame_errors(cfg: VariationConfig, n_frames: int, rng: np.random.Generator) -> FloatArray:
    """Translation error of each component's nominal frame against its true coupling.

    Parameters
    ----------
    cfg : VariationConfig
        Its ``calibration.frames`` is the 1-sigma per axis [m] (0 when the source is off).
    n_frames : int
        Number of component frames, in the order the cell lists them.
    rng : numpy.random.Generator
        The cell's generator (its seed); nothing is drawn when the magnitude is 0.

    Returns
    -------
    ndarray, shape (n_frames, 3)
        World-frame offsets [m] to add to the true couplings' positions.
    """
    sigma = float(cfg.sigma("calibration", "frames"))
    if sigma == 0.0:
        return np.zeros((n_frames, 3))
    return rng.normal(0.0, sigma, (n_frames, 3))


ToolKind = Literal["gripper", "screwdriver"]


def seated_reading(feature: str, kind: ToolKind, tool2world: FloatArray,
                   datum2world: FloatArray | None, delta2world: FloatArray,
                   part2tool: FloatArray, slip: float, dimension: float,
                   screw_depth: float, noise: float, limits: InsertionLimits) -> SeatReading:
    """Where a part released (or a screw fastened) at the tool frame actually sits.

    The robot was taught on the nominal housing, so the seat it aims at is its tool frame at
    the end of the insertion; the true seat is that pose carried by the housing's
    displacement: ``seat2world = delta2world @ tool2world``. The part's deviation from the
    true seat, in the seat frame (z into the housing), is
    ``e = inv(seat2world) @ tool2world @ part2tool``, less ``slip`` along z.

    A gripper's part whose axial deviation is within ``[-engagement, compliance]`` is clipped
    and sits on its stop: its height does not depend on ``e`` (module docstring, "Why not
    proud when short"). Only a part that missed the seat across (on the chamfer,
    ``jam_height``) or stands short beyond the clip's engagement reads proud, and it is NOK.
    A screw's head sits ``screw_depth`` deeper than nominal (torque scatter, symmetric).

    Parameters
    ----------
    feature : str
        Part name, for the reason.
    kind : {"gripper", "screwdriver"}
        A part pressed in by the gripper, or a screw that pulls itself in.
    tool2world : ndarray, shape (4, 4)
        Tool frame at the end of the insertion (z into the part).
    datum2world : ndarray, shape (4, 4) or None
        Taught reference surface of the nominal housing (z into the housing); None: the
        height is measured from the nominal seat.
    delta2world : ndarray, shape (4, 4)
        True housing pose times the inverse of its nominal pose (world frame).
    part2tool : ndarray, shape (4, 4)
        The part in the tool frame (the grasp offset; identity for a screw).
    slip, dimension, screw_depth, noise : float
        [m]: slip in the fingers (>= 0), the part's height deviation, extra depth the screw
        head was pulled in by the torque, the station's reading noise.
    limits : InsertionLimits

    Returns
    -------
    SeatReading
        Height [m] of the part's top above the true datum (world z, as ``flange_z`` minus a
        datum measures it on the nominal cell), whether it
        is seated without damage, and the reason when not.
    """
    seat2world = delta2world @ tool2world
    e = (np.linalg.inv(seat2world) @ tool2world @ part2tool)[:3, 3]
    lateral = float(math.hypot(e[0], e[1]))
    depth = float(e[2]) - slip          # > 0: pressed beyond the seat; < 0: short of it
    proud = 0.0
    reason = ""
    capture = limits.screw_capture if kind == "screwdriver" else limits.capture
    if lateral > capture:
        proud = limits.jam_height
        reason = (f"{feature}: missed the seat by {lateral * 1e3:.2f} mm across (capture "
                  f"{capture * 1e3:.2f} mm); it rests on the chamfer")
    elif kind == "gripper":
        if -depth > limits.engagement:          # the clip has not snapped: it stands proud
            proud = -depth
            reason = (f"{feature}: stands {proud * 1e3:.2f} mm short of its seat (the clip "
                      f"engages within {limits.engagement * 1e3:.2f} mm)")
        elif depth > limits.compliance:
            reason = (f"{feature}: pressed {depth * 1e3:.2f} mm beyond its seat (the "
                      f"gripper gives {limits.compliance * 1e3:.2f} mm): damaged")
    top2world = seat2world.copy()
    top2world[:3, 3] -= seat2world[:3, 2] * (proud - screw_depth)
    ref2world = seat2world if datum2world is None else delta2world @ datum2world
    height = float(top2world[2, 3] - ref2world[2, 3]) + dimension + noise
    return SeatReading(height, not reason, reason)


__all__ = ["DEFAULT_VARIATION", "SOURCES", "InsertionLimits", "RunVariation", "ToolKind",
           "VariationConfig", "draw_run_variation", "frame_errors", "parse_variation",
           "seated_reading"]
