"""Mutable state records of the simulated cell (hexapod models, telemetry)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from .scene import HexapodBodies

FloatArray = NDArray[np.float64]


@dataclass
class HexapodModel:
    """One hexapod: its bodies, brakes and (when braked) the brake constraint."""

    bodies: HexapodBodies
    brakes: bool = True
    brake_constraint: int | None = None
    #: (top2base, length margin, angle margin) of the last full limit evaluation.
    last_check: tuple[FloatArray, float, float] | None = None
    n_full_checks: int = 0
    #: (top2base, leg lengths, min margin) of the last reported state.
    margin_cache: tuple[FloatArray, FloatArray, float] | None = None

    @property
    def top_radius(self) -> float:
        """Largest distance of a top joint from the plate centre (m)."""
        if self._top_radius is None:
            self._top_radius = float(np.max(np.linalg.norm(self.bodies.geometry.top_joints,
                                                           axis=1)))
        return self._top_radius

    _top_radius: float | None = None


@dataclass
class Telemetry:
    """Samples recorded during dynamic motion (for Fig. 2.5d-style plots)."""

    t: list[float] = field(default_factory=list)
    tau: list[FloatArray] = field(default_factory=list)
    rail: list[float] = field(default_factory=list)
    table: list[float] = field(default_factory=list)
    legs: dict[str, list[FloatArray]] = field(default_factory=dict)
    leg_t: dict[str, list[float]] = field(default_factory=dict)
    min_margin: dict[str, float] = field(default_factory=dict)
