"""The simulated cell's recorded dynamics as the engine's :class:`~engine.capabilities.
MotionTelemetry` (the stepping appends to a :class:`~sim.cell.state.Telemetry` while a
recording runs)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from engine.capabilities import MotionTelemetry

from .state import Telemetry

if TYPE_CHECKING:
    from .core import CellCore


def motion_telemetry(tel: Telemetry, core: CellCore) -> MotionTelemetry:
    """The samples of ``tel`` as arrays, with the joint torque and leg-length limits."""
    n_joints = len(core.effort)
    return MotionTelemetry(
        t=np.asarray(tel.t, dtype=np.float64),
        tau=np.asarray(tel.tau, dtype=np.float64).reshape(-1, n_joints),
        tau_limit=np.asarray(core.effort, dtype=np.float64).copy(),
        rail=np.asarray(tel.rail, dtype=np.float64),
        table=np.asarray(tel.table, dtype=np.float64),
        legs={n: np.asarray(v, dtype=np.float64).reshape(-1, 6) for n, v in tel.legs.items()},
        leg_t={n: np.asarray(v, dtype=np.float64) for n, v in tel.leg_t.items()},
        leg_limits={h.bodies.name: (float(h.bodies.geometry.leg_length[0]),
                                    float(h.bodies.geometry.leg_length[1]))
                    for h in core.hexapods.values()},
        min_margin={n: float(m) for n, m in tel.min_margin.items()})
