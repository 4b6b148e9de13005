"""Hexapod plans of the example workspace: X07 <-> X82 (thesis 3.2.1, (3.23)).

The real plans come from the layout module (``cell layout plan --json``, :mod:`sim.layout`),
which knows the hexapods' kinematics and the workpieces' anchors. The engine may not import
``sim``, so a composition root (``cell init``) passes those plans to
:func:`~engine.behaviours.examples.install_examples`. When none are given (the fake cell in
tests), :func:`synthetic_plans` makes plans of the same format from the cell itself: the
current top-plate poses are the X07 layout, the X82 layout is each plate moved by a few
millimetres (well inside every hexapod's workspace), and each change goes A -> T0 -> B through
a via pose raised above the midpoint, both segments timed by the minimum-jerk polynomial (A.28)
and SLERP (A.33), like the layout module's ``via_neutral`` route.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from skills.ptp import minimum_jerk_pose

from ...ports import Cell

FloatArray = NDArray[np.float64]

#: Top-plate displacement [m] from the X07 to the X82 layout, cycled over the hexapods.
X82_OFFSETS = ((0.0, 0.008, 0.006), (0.008, 0.0, -0.004), (-0.006, -0.006, 0.004))
#: Height [m] of the via pose T0 above the midpoint of A and B.
VIA_RAISE = 0.004
#: Duration [s] of each segment (A -> T0, T0 -> B) and its samples.
SEGMENT_DURATION = 1.5
SEGMENT_SAMPLES = 76


def _route(a: FloatArray, b: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Times (K,) and poses (K, 7) of A -> T0 -> B, rest to rest at T0."""
    via = a.copy()
    via[:3] = 0.5 * (a[:3] + b[:3]) + [0.0, 0.0, VIA_RAISE]
    t = np.linspace(0.0, SEGMENT_DURATION, SEGMENT_SAMPLES)
    first = minimum_jerk_pose(a, via, SEGMENT_DURATION, t).pose
    second = minimum_jerk_pose(via, b, SEGMENT_DURATION, t).pose
    times = np.concatenate([t, SEGMENT_DURATION + t[1:]])
    return times, np.concatenate([first, second[1:]])


def _plan(frm: str, to: str, tops: dict[str, tuple[FloatArray, FloatArray]]) -> dict[str, Any]:
    hexapods = []
    for name, (a, b) in tops.items():
        times, poses = _route(a, b)
        hexapods.append({"hexapod": name, "valid": True, "route": "via_neutral_raised",
                         "times": times.tolist(), "poses_world": poses.tolist()})
    return {"from": frm, "to": to, "status": "ok", "reason": "",
            "pose_format": "[x, y, z, qw, qx, qy, qz], world frame",
            "source": "engine.behaviours.examples.plans (synthetic)", "hexapods": hexapods}


def synthetic_plans(cell: Cell) -> dict[str, Any]:
    """``{"plans": [X07 -> X82, X82 -> X07]}`` for ``cell``'s hexapods, X07 = where they are."""
    x07: dict[str, FloatArray] = {}
    x82: dict[str, FloatArray] = {}
    for i, name in enumerate(sorted(cell.hexapods)):
        top = np.asarray(cell.hexapods[name].state().top_pose, dtype=np.float64)
        x07[name] = top
        moved = top.copy()
        moved[:3] += X82_OFFSETS[i % len(X82_OFFSETS)]
        x82[name] = moved
    return {"plans": [_plan("X07", "X82", {n: (x07[n], x82[n]) for n in x07}),
                      _plan("X82", "X07", {n: (x82[n], x07[n]) for n in x07})]}
