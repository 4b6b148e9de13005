"""Recording the simulated cell's dynamics: the samples the stepper appends to a
:class:`Telemetry` after every dynamic step while a recording runs, and their conversion to
the engine's :class:`~engine.capabilities.MotionTelemetry`."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from engine.capabilities import MotionTelemetry

if TYPE_CHECKING:
    from .parts import HexapodModel

FloatArray = NDArray[np.float64]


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


def motion_telemetry(tel: Telemetry, effort: FloatArray, hexapods: Iterable[HexapodModel]
                     ) -> MotionTelemetry:
    """The samples of ``tel`` as arrays, with the joint torque limits ``effort`` (n_joints,)
    [N m] and the leg-length limits of ``hexapods``."""
    n_joints = len(effort)
    return MotionTelemetry(
        t=np.asarray(tel.t, dtype=np.float64),
        tau=np.asarray(tel.tau, dtype=np.float64).reshape(-1, n_joints),
        tau_limit=np.asarray(effort, dtype=np.float64).copy(),
        rail=np.asarray(tel.rail, dtype=np.float64),
        table=np.asarray(tel.table, dtype=np.float64),
        legs={n: np.asarray(v, dtype=np.float64).reshape(-1, 6) for n, v in tel.legs.items()},
        leg_t={n: np.asarray(v, dtype=np.float64) for n, v in tel.leg_t.items()},
        leg_limits={h.name: (float(h.geometry.leg_length[0]), float(h.geometry.leg_length[1]))
                    for h in hexapods},
        min_margin={n: float(m) for n, m in tel.min_margin.items()})
