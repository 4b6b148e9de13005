"""The fake cell's two fixture layouts and its hexapod planner (a test double of 3.23).

The fake has no hexapod kinematics worth planning with, but the engine's reconfiguration must
be exercised on it the way the simulated cell plans: from the **measured** top plates to a
workpiece's layout. Its layouts are X07 (the top plates where the fake starts) and X82 (each
plate moved by a few millimetres, well inside every workspace). A route goes from the measured
plate through a via pose T0 raised above the midpoint to the goal, both segments timed by the
minimum-jerk polynomial (A.28) with SLERP (A.33), like the layout module's ``via_neutral``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from skills.ptp import minimum_jerk_pose
from skills.quaternions import quaternion_distance

from ..capabilities import HexapodRoutes
from ..errors import BadInput

FloatArray = NDArray[np.float64]

#: Top-plate displacement [m] from the X07 to the X82 layout, cycled over the hexapods.
X82_OFFSETS = ((0.0, 0.008, 0.006), (0.008, 0.0, -0.004), (-0.006, -0.006, 0.004))
#: Height [m] of the via pose T0 above the midpoint of A and B.
VIA_RAISE = 0.004
#: Duration [s] of each segment (A -> T0, T0 -> B) and its samples.
SEGMENT_DURATION = 1.5
SEGMENT_SAMPLES = 76
#: Position [m] and angle [rad] within which a plate counts as at a layout pose.
AT_POSE = (1e-3, 0.005)
ROUTE = "via_neutral_raised"


def via_route(a: FloatArray, b: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Times (K,) and poses (K, 7) of A -> T0 -> B, rest to rest at T0."""
    via = a.copy()
    via[:3] = 0.5 * (a[:3] + b[:3]) + [0.0, 0.0, VIA_RAISE]
    t = np.linspace(0.0, SEGMENT_DURATION, SEGMENT_SAMPLES)
    first = minimum_jerk_pose(a, via, SEGMENT_DURATION, t).pose
    second = minimum_jerk_pose(via, b, SEGMENT_DURATION, t).pose
    return np.concatenate([t, SEGMENT_DURATION + t[1:]]), np.concatenate([first, second[1:]])


def example_layouts(tops: Mapping[str, FloatArray]) -> dict[str, dict[str, FloatArray]]:
    """X07 = ``tops`` (hexapod -> pose (7,)), X82 = each moved by :data:`X82_OFFSETS` (in name
    order)."""
    x82 = {}
    for i, name in enumerate(sorted(tops)):
        moved = np.asarray(tops[name], dtype=np.float64).copy()
        moved[:3] += X82_OFFSETS[i % len(X82_OFFSETS)]
        x82[name] = moved
    return {"X07": {n: np.asarray(p, dtype=np.float64).copy() for n, p in tops.items()},
            "X82": x82}


def _near(a: FloatArray, b: FloatArray) -> bool:
    return (float(np.linalg.norm(a[:3] - b[:3])) <= AT_POSE[0]
            and float(quaternion_distance(a[3:], b[3:])) <= AT_POSE[1])


class FakeLayouts:
    """:class:`~engine.capabilities.HexapodPlanner` of the fake cell.

    Parameters
    ----------
    tops : mapping of str to ndarray
        The plates' initial poses (the X07 layout).
    """

    def __init__(self, tops: Mapping[str, FloatArray]) -> None:
        self.layouts = example_layouts(tops)
        self.workpiece = "X07"

    def set_workpiece(self, name: str) -> None:
        """Record that the plates hold ``name``."""
        if name not in self.layouts:
            raise BadInput(f"workpiece: expected one of {sorted(self.layouts)}, got {name!r}")
        self.workpiece = name

    def at(self, measured: Mapping[str, FloatArray]) -> str:
        """The workpiece whose layout every plate is at, else ""."""
        for w, poses in self.layouts.items():
            if all(_near(np.asarray(measured[n]), p) for n, p in poses.items()):
                return w
        return ""

    def plan(self, measured: Mapping[str, FloatArray], margins: Mapping[str, float],
             goal: str, solution: Path | None = None) -> HexapodRoutes:
        """Routes from the measured plates to ``goal``; a plate at its goal is left alone."""
        if solution is not None:
            raise BadInput("the fake cell plans only with its own layouts")
        if goal not in self.layouts:
            raise BadInput(f"workpiece {goal!r} is not in the layout; it has "
                           f"{sorted(self.layouts)}")
        plan = {}
        for name, target in self.layouts[goal].items():
            now = np.asarray(measured[name], dtype=np.float64)
            if not _near(now, target):
                plan[name] = via_route(now, target)
        return HexapodRoutes(self.at(measured), goal, plan, dict.fromkeys(plan, ROUTE),
                             {n: float(margins[n]) for n in plan}, 0.0, 1e-3)

    def document(self, start: str, goal: str) -> dict[str, Any]:
        """The plan ``start`` -> ``goal`` between two layouts, in the layout module's JSON
        form (``cell layout plan --json``)."""
        for w in (start, goal):
            if w not in self.layouts:
                raise BadInput(f"workpiece {w!r} is not in the layout; it has "
                               f"{sorted(self.layouts)}")
        hexapods = []
        for name in sorted(self.layouts[start]):
            times, poses = via_route(self.layouts[start][name], self.layouts[goal][name])
            hexapods.append({"hexapod": name, "valid": True, "route": ROUTE,
                             "times": times.tolist(), "poses_world": poses.tolist()})
        return {"from": start, "to": goal, "status": "ok", "reason": "",
                "pose_format": "[x, y, z, qw, qx, qy, qz], world frame",
                "source": "engine.fake.layouts (synthetic)", "hexapods": hexapods}


def plate_route(name: str, now: FloatArray, goal: FloatArray,
                margin: Callable[[FloatArray], float]) -> HexapodRoutes:
    """A straight minimum-jerk route of one top plate (thesis 3.2) from ``now`` to ``goal``
    (world (7,)), every sample checked with ``margin`` (>= 0 inside the leg limits); raises
    BadInput when a sample leaves them. A plate already at ``goal`` gets no plan."""
    now = np.asarray(now, dtype=np.float64)
    goal = np.asarray(goal, dtype=np.float64)
    if _near(now, goal):
        return HexapodRoutes("", name, {}, {}, {}, 0.0, 1e-3)
    t = np.linspace(0.0, 2.0 * SEGMENT_DURATION, 2 * SEGMENT_SAMPLES - 1)
    poses = minimum_jerk_pose(now, goal, float(t[-1]), t).pose
    margins = np.array([margin(p) for p in poses])
    if margins.min() < 0.0:
        k = int(np.argmin(margins))
        raise BadInput(f"{name}: the straight path to the taught pose leaves the leg limits by "
                       f"{-margins[k] * 1e3:.1f} mm at t = {t[k]:.2f} s; teach a pose inside "
                       "the limits")
    return HexapodRoutes("", name, {name: (t, poses)}, {name: "direct"},
                         {name: float(margins.min())}, 0.0, 1e-3)
