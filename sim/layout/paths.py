"""Reconfiguration paths of the hexapod top plates (thesis 3.2.1, (3.23), A.2.2).

For a change from workpiece A to workpiece B, the robot moves every top plate from T_iA to T_iB
(both in the hexapod's base frame, from the layout solution). Each segment is a straight line in
position and a SLERP in orientation, both timed by the minimum-jerk polynomial
s(t) = 10 (t/T)^3 - 15 (t/T)^4 + 6 (t/T)^5 (A.28, A.33), rest to rest. The thesis's route goes
through the neutral pose T0 (3.14): A -> T0 -> B (3.23). Straight-line paths between two feasible
poses are not guaranteed to stay in the workspace, so every route is checked **densely** (at
least 200 samples per segment) against the leg-length, joint-angle and top-rotation limits
(3.7, 3.17) with the vectorised kinematics of :mod:`sim.hexapod.kinematics`.

Routes tried, in order, until one stays inside every limit:

1. ``via_neutral``: A -> T0 -> B (3.23).
2. ``via_neutral_raised_<mm>`` / ``via_neutral_lowered_<mm>``: the via pose T0 moved along the
   base z axis (in 10 mm steps, up to 40 mm).
3. ``translate_then_rotate``: A -> (R_A, t0) -> T0 -> (R_B, t0) -> B: move to the neutral
   position at fixed orientation, rotate there, then move out.
4. ``rotate_then_translate``: A -> (I, t_A) -> T0 -> (I, t_B) -> B.

The direct route A -> B is always evaluated as well, for comparison (Fig. 3.4), but is never
chosen. When no route is valid for some hexapod the plan is refused, and the reason names the
hexapod, the leg, the limit and where along the path (segment, time, progress) the first
violation of the thesis's route occurs.

Since the base frame is fixed in the world, straight lines and SLERPs in the base frame are
straight lines and SLERPs in the world frame; the output trajectories are the top-plate poses
B_i T(t) in the world frame as 7-vectors ``[x, y, z, qw, qx, qy, qz]``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sim.hexapod.geometry import neutral_top2base
from sim.hexapod.kinematics import check_pose, leg_lengths, limit_margins
from skills.rotations import (
    matrix_from_quaternion,
    quaternion_from_matrix,
    slerp,
    transform_from_pose,
)

from .verify import top_plates

FloatArray = NDArray[np.float64]

#: Fewest samples per segment accepted by the dense check (issue 3: "at least 200").
MIN_SAMPLES_PER_SEGMENT = 200
#: Heights (m) by which the via pose T0 is raised (+) or lowered (-) in route 2.
VIA_HEIGHT_OFFSETS = (0.01, -0.01, 0.02, -0.02, 0.03, -0.03, 0.04, -0.04)


def minimum_jerk_progress(tau: FloatArray) -> FloatArray:
    """s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 for normalised time tau in [0, 1] (A.33)."""
    return tau ** 3 * (10.0 + tau * (-15.0 + 6.0 * tau))


def _pose7_from_transform(T: FloatArray) -> FloatArray:
    """[x, y, z, qw, qx, qy, qz] of transform(s) (..., 4, 4)."""
    return np.concatenate([T[..., :3, 3], quaternion_from_matrix(T[..., :3, :3])], axis=-1)


def segment_poses(T_a: FloatArray, T_b: FloatArray, n_samples: int) -> FloatArray:
    """Minimum-jerk line + SLERP from T_a to T_b at ``n_samples`` equal time steps (A.20).

    Parameters
    ----------
    T_a, T_b : ndarray, shape (4, 4)
        Start and end pose (any common frame).
    n_samples : int
        Samples including both ends.

    Returns
    -------
    poses : ndarray, shape (n_samples, 4, 4)
    """
    s = minimum_jerk_progress(np.linspace(0.0, 1.0, n_samples))
    q = slerp(quaternion_from_matrix(T_a[:3, :3]), quaternion_from_matrix(T_b[:3, :3]), s)
    out = np.zeros((n_samples, 4, 4))
    out[:, :3, :3] = matrix_from_quaternion(q)
    out[:, :3, 3] = T_a[:3, 3] + s[:, None] * (T_b[:3, 3] - T_a[:3, 3])
    out[:, 3, 3] = 1.0
    return out


@dataclass(frozen=True)
class RouteCheck:
    """A route of one hexapod, sampled and checked against its limits.

    Attributes
    ----------
    name : str
        Route name (see the module docstring).
    waypoints : ndarray, shape (S + 1, 4, 4)
        Start, via poses and end, base frame.
    times : ndarray, shape (K,)
        Sample times from 0 (s); K = S (n - 1) + 1 for S segments of n samples.
    top2base : ndarray, shape (K, 4, 4)
        Sampled top-plate poses, base frame.
    margins : dict of str to float
        Smallest slack of each limit kind along the route (m or rad), >= 0 when satisfied.
    violation : str or None
        The first violation along the route in words, ``None`` when the route is valid.
    """

    name: str
    waypoints: FloatArray
    times: FloatArray
    top2base: FloatArray
    margins: dict[str, float]
    violation: str | None

    @property
    def valid(self) -> bool:
        """True when the route stays inside every limit at every sample."""
        return self.violation is None

    @property
    def worst_margin(self) -> float:
        """Smallest margin of any kind (m or rad; mixed units, for ranking only)."""
        return min(self.margins.values())

    def summary(self) -> dict[str, Any]:
        """Plain JSON types: name, validity, margins and the violation."""
        return {"route": self.name, "valid": self.valid, "margins": dict(self.margins),
                "violation": self.violation}


def check_route(geom: Any, waypoints: Sequence[FloatArray], name: str, *,
                duration_per_segment: float, samples_per_segment: int,
                tol: float = 1e-9) -> RouteCheck:
    """Sample a rest-to-rest route through ``waypoints`` and check every limit at every sample.

    Parameters
    ----------
    geom : HexapodGeometry
        The hexapod (limits (3.7), (3.17)).
    waypoints : sequence of ndarray, shape (4, 4)
        Start, via poses, end (base frame).
    name : str
        Route name for reports.
    duration_per_segment : float
        Time of each segment (s).
    samples_per_segment : int
        Samples per segment including its ends.
    tol : float, optional
        Accepted violation (m or rad).
    """
    n = samples_per_segment
    wps = np.asarray(waypoints, dtype=np.float64)
    segs = [segment_poses(wps[k], wps[k + 1], n) for k in range(len(wps) - 1)]
    poses = np.concatenate([segs[0]] + [s[1:] for s in segs[1:]], axis=0)
    n_seg = len(segs)
    times = np.linspace(0.0, n_seg * duration_per_segment, n_seg * (n - 1) + 1)
    margins = {k: float(np.min(v)) for k, v in limit_margins(geom, poses).items()}
    violation = None
    if min(margins.values()) < -tol:
        first = check_pose(geom, poses, tol=tol)[0]
        sample = int(first.sample or 0)
        seg = min(sample // (n - 1), n_seg - 1)
        frac = (sample - seg * (n - 1)) / (n - 1)
        violation = (f"{first.describe()}; t = {times[sample]:.3f} s, segment {seg + 1} of "
                     f"{n_seg}, {100.0 * frac:.0f} % along it")
    return RouteCheck(name, wps, times, poses, margins, violation)


def _with_translation(R_from: FloatArray, t: FloatArray) -> FloatArray:
    T = np.eye(4)
    T[:3, :3] = R_from[:3, :3]
    T[:3, 3] = t
    return T


def candidate_routes(T_from: FloatArray, T_to: FloatArray, T0: FloatArray
                     ) -> list[tuple[str, list[FloatArray]]]:
    """Named waypoint lists tried in order (module docstring), all in the base frame."""
    routes: list[tuple[str, list[FloatArray]]] = [("via_neutral", [T_from, T0, T_to])]
    for dz in VIA_HEIGHT_OFFSETS:
        Tv = T0.copy()
        Tv[2, 3] += dz
        word = "raised" if dz > 0 else "lowered"
        routes.append((f"via_neutral_{word}_{abs(dz) * 1000:.0f}mm", [T_from, Tv, T_to]))
    t0 = T0[:3, 3]
    routes.append(("translate_then_rotate",
                   [T_from, _with_translation(T_from, t0), T0, _with_translation(T_to, t0),
                    T_to]))
    eye = np.eye(4)
    routes.append(("rotate_then_translate",
                   [T_from, _with_translation(eye, T_from[:3, 3]), T0,
                    _with_translation(eye, T_to[:3, 3]), T_to]))
    return routes


@dataclass(frozen=True)
class HexapodPath:
    """The chosen route of one hexapod and its comparison with the direct route.

    Attributes
    ----------
    hexapod : str
        Name.
    base2world : ndarray, shape (4, 4)
        B_i.
    chosen : RouteCheck or None
        First valid route, ``None`` when every route violates a limit.
    direct : RouteCheck
        The direct route A -> B (comparison only).
    via_neutral : RouteCheck
        The thesis's route A -> T0 -> B (3.23).
    tried : list of RouteCheck
        Every route tried, in order.
    """

    hexapod: str
    base2world: FloatArray
    chosen: RouteCheck | None
    direct: RouteCheck
    via_neutral: RouteCheck
    tried: list[RouteCheck]

    @property
    def valid(self) -> bool:
        """True when some route is inside every limit."""
        return self.chosen is not None

    def poses_world(self) -> FloatArray:
        """Chosen top-plate poses in the world frame, shape (K, 7) ``[x, y, z, qw, qx, qy, qz]``.

        Raises
        ------
        ValueError
            When the path was refused.
        """
        if self.chosen is None:
            raise ValueError(f"Expected a valid path for {self.hexapod}, got a refused one")
        q = _pose7_from_transform(self.base2world[None] @ self.chosen.top2base)
        # One continuous quaternion sign along the path (w >= 0 per sample would flip at pi).
        dots = np.sum(q[1:, 3:] * q[:-1, 3:], axis=-1)
        flips = np.concatenate([[1.0], np.cumprod(np.where(dots < 0.0, -1.0, 1.0))])
        q[:, 3:] *= flips[:, None]
        return q

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON types; the trajectory only for a valid path."""
        out: dict[str, Any] = {
            "hexapod": self.hexapod, "valid": self.valid,
            "route": None if self.chosen is None else self.chosen.name,
            "direct": self.direct.summary(), "via_neutral": self.via_neutral.summary(),
            "tried": [r.summary() for r in self.tried],
        }
        if self.chosen is not None:
            out["waypoints_base"] = _pose7_from_transform(self.chosen.waypoints).tolist()
            out["times"] = self.chosen.times.tolist()
            out["poses_world"] = self.poses_world().tolist()
        return out


@dataclass(frozen=True)
class ReconfigurationPlan:
    """Top-plate trajectories for a change from one workpiece to another (3.23).

    Attributes
    ----------
    from_workpiece, to_workpiece : str
        Names of A and B.
    status : {"ok", "refused"}
        ``refused`` when some hexapod has no valid route.
    reason : str or None
        For a refused plan: which hexapod, leg, limit and where along the path.
    hexapods : list of HexapodPath
        One per hexapod, in problem order. The robot moves the plates one after another; each
        trajectory starts at t = 0.
    duration_per_segment : float
        Time of one segment (s).
    samples_per_segment : int
        Samples per segment of the dense check.
    geometries : list of HexapodGeometry
        The hexapods' geometries (for :meth:`leg_lengths` and the plots; not serialised).
    """

    from_workpiece: str
    to_workpiece: str
    status: str
    reason: str | None
    hexapods: list[HexapodPath]
    duration_per_segment: float
    samples_per_segment: int
    geometries: list[Any] = field(default_factory=list, repr=False)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON types (times in s, poses ``[x, y, z, qw, qx, qy, qz]`` in m)."""
        return {"from": self.from_workpiece, "to": self.to_workpiece, "status": self.status,
                "reason": self.reason, "duration_per_segment": self.duration_per_segment,
                "samples_per_segment": self.samples_per_segment,
                "pose_format": "[x, y, z, qw, qx, qy, qz], world frame",
                "hexapods": [h.to_dict() for h in self.hexapods]}

    def leg_lengths(self, index: int, route: str = "chosen") -> tuple[FloatArray, FloatArray]:
        """Times (K,) and leg lengths (K, 6) (m) of hexapod ``index`` along a route.

        ``route`` is ``"chosen"``, ``"direct"`` or ``"via_neutral"``.
        """
        hp = self.hexapods[index]
        rc = {"chosen": hp.chosen, "direct": hp.direct, "via_neutral": hp.via_neutral}[route]
        if rc is None:
            rc = hp.via_neutral
        return rc.times, leg_lengths(self.geometries[index], rc.top2base)


def plan_hexapod(name: str, geom: Any, base2world: FloatArray, T_from: FloatArray,
                 T_to: FloatArray, T0: FloatArray, *, duration_per_segment: float,
                 samples_per_segment: int) -> HexapodPath:
    """Check the direct route and the candidate routes of one hexapod; keep the first valid."""
    # The direct route takes the same total time as the thesis's two segments (3.23).
    direct = check_route(geom, [T_from, T_to], "direct",
                         duration_per_segment=2.0 * duration_per_segment,
                         samples_per_segment=2 * samples_per_segment - 1)
    tried: list[RouteCheck] = []
    chosen = None
    for route_name, wps in candidate_routes(T_from, T_to, T0):
        rc = check_route(geom, wps, route_name, duration_per_segment=duration_per_segment,
                         samples_per_segment=samples_per_segment)
        tried.append(rc)
        if rc.valid:
            chosen = rc
            break
    return HexapodPath(name, base2world, chosen, direct, tried[0], tried)


def _index(names: Sequence[str], name: str, what: str) -> int:
    if name not in names:
        raise ValueError(f"Expected {what} to be one of {list(names)}, got {name!r}")
    return list(names).index(name)


def _check_timing(duration_per_segment: float, samples_per_segment: int) -> float:
    duration = float(duration_per_segment)
    if not np.isfinite(duration) or duration <= 0.0:
        raise ValueError(f"Expected duration_per_segment > 0 s, got {duration_per_segment!r}")
    if isinstance(samples_per_segment, bool) or not isinstance(samples_per_segment, int) \
            or samples_per_segment < MIN_SAMPLES_PER_SEGMENT:
        raise ValueError(f"Expected samples_per_segment to be an integer >= "
                         f"{MIN_SAMPLES_PER_SEGMENT}, got {samples_per_segment!r}")
    return duration


def plan_from_top_plates(problem: Any, solution: Any, top2base_now: Sequence[FloatArray],
                         to_workpiece: str, *, from_name: str = "measured",
                         duration_per_segment: float = 2.0,
                         samples_per_segment: int = MIN_SAMPLES_PER_SEGMENT
                         ) -> ReconfigurationPlan:
    """Top-plate trajectories from where the plates are now to workpiece B's layout (3.23).

    The start of each hexapod's route is its **measured** top plate, not a layout pose: a
    plate left between two layouts (a preempt during a carry) is planned from where it is,
    through the neutral pose T0 (3.14), to T_iB, and the route is checked densely like any
    other (3.7, 3.17).

    Parameters
    ----------
    problem : LayoutProblem
        Geometry and limits of every hexapod.
    solution : LayoutSolution
        The installed layout (bases, workpiece poses, theta); T_iB from (3.9).
    top2base_now : sequence of ndarray, shape (4, 4)
        Each hexapod's top plate now, in its base frame, in problem order.
    to_workpiece : str
        Name of B.
    from_name : str, optional
        What the plan's ``from_workpiece`` says (a workpiece name, or ``"measured"``).
    duration_per_segment, samples_per_segment
        As :func:`plan_reconfiguration`.

    Raises
    ------
    ValueError
        For an unknown workpiece, a wrong number of plates, a non-positive duration or too
        few samples.
    """
    names = [w.name for w in problem.workpieces]
    b = _index(names, to_workpiece, "to_workpiece")
    duration = _check_timing(duration_per_segment, samples_per_segment)
    starts = [np.asarray(T, dtype=np.float64) for T in top2base_now]
    if len(starts) != problem.n_hexapods or any(T.shape != (4, 4) for T in starts):
        raise ValueError(f"Expected {problem.n_hexapods} top-plate transforms (4, 4), got "
                         f"{[T.shape for T in starts]}")
    bases = np.asarray(solution.bases)
    T = top_plates(problem, bases, np.asarray(solution.workpieces), np.asarray(solution.theta))
    paths = []
    reasons = []
    for i, h in enumerate(problem.hexapods):
        hp = plan_hexapod(h.name, h.geometry, transform_from_pose(bases[i]), starts[i], T[b, i],
                          neutral_top2base(h.geometry), duration_per_segment=duration,
                          samples_per_segment=samples_per_segment)
        paths.append(hp)
        if not hp.valid:
            reasons.append(f"{h.name}: no route stays inside the limits ({len(hp.tried)} "
                           f"tried); via T0: {hp.via_neutral.violation}")
    status = "ok" if not reasons else "refused"
    return ReconfigurationPlan(from_name, to_workpiece, status,
                               "; ".join(reasons) if reasons else None, paths, duration,
                               samples_per_segment, [h.geometry for h in problem.hexapods])


def plan_reconfiguration(problem: Any, solution: Any, from_workpiece: str, to_workpiece: str,
                         *, duration_per_segment: float = 2.0,
                         samples_per_segment: int = MIN_SAMPLES_PER_SEGMENT
                         ) -> ReconfigurationPlan:
    """Top-plate trajectories for the change from workpiece A to workpiece B (3.23).

    Parameters
    ----------
    problem : LayoutProblem
        Geometry and limits of every hexapod.
    solution : LayoutSolution
        Bases p_b,i, workpiece poses and theta; the top plates T_iA, T_iB are re-derived from
        them by (3.9).
    from_workpiece, to_workpiece : str
        Names of A and B.
    duration_per_segment : float, optional
        Time of each rest-to-rest segment (s); the thesis's route has two (T/2 each in (3.23)).
    samples_per_segment : int, optional
        Samples per segment of the dense limit check, at least 200.

    Returns
    -------
    plan : ReconfigurationPlan
        ``status == "refused"`` with a ``reason`` naming hexapod, leg, limit and where along the
        path when some hexapod has no valid route.

    Raises
    ------
    ValueError
        For an unknown workpiece name, a non-positive duration or too few samples.
    """
    names = [w.name for w in problem.workpieces]
    a = _index(names, from_workpiece, "from_workpiece")
    _index(names, to_workpiece, "to_workpiece")
    T = top_plates(problem, np.asarray(solution.bases), np.asarray(solution.workpieces),
                   np.asarray(solution.theta))
    return plan_from_top_plates(problem, solution, list(T[a]), to_workpiece,
                                from_name=from_workpiece,
                                duration_per_segment=duration_per_segment,
                                samples_per_segment=samples_per_segment)
