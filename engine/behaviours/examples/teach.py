"""Teach the example workspace's skills from scripted demonstrations (thesis 2.3.1-2.3.2).

A kinesthetic demonstration records the arm's joints while the operator guides it. Here the
"operator" is a script: the arm is moved along a smooth joint path (a minimum-jerk timing of a
quadratic curve through a via configuration near the raised start configuration, A.28) by the
cell's own controller, and the joints are sampled from ``arm.state()`` every
:data:`SAMPLE_PERIOD` seconds of cell time, exactly as a teach session records them. The
recording is fitted as an AL-DMP (3.3) and stored as a named skill with provenance
``source: "teach"`` and its demonstration. Poses are "marked" as button A does: the current
joint configuration (``joint_pose``) or a pose near a component (``cartesian_pose``).

Every pose comes from the cell's components (``cell.components()``, ``cell.status()``), so the
same script teaches the fake cell and the simulation: parts wait on the ``trolley`` (or on a
tray beside the tool rack when no trolley is in reach), the headlight housing sits on the
``hexapod`` top plates, the round part on the rotary table. Taught poses keep the start
orientation turned toward them about the vertical (as joint 1 turns the arm).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from skills.ptp import minimum_jerk, minimum_jerk_pose
from skills.quaternions import quaternion_multiply

from ...demonstration import Demonstration
from ...errors import DeviceError, NotFound
from ...operations import teach
from ...operations.teach import FitOptions
from ...ports import Cell, MotionStatus, wait
from ...provenance import Provenance
from ...store import Skill, SkillStore

FloatArray = NDArray[np.float64]

#: Joint sampling period of a recorded demonstration [s] (50 Hz).
SAMPLE_PERIOD = 0.02
#: Peak joint speed [rad/s] of a demonstrated transfer.
DEMO_JOINT_SPEED = 0.8
#: How the scripted demonstrations are fitted (AL-DMP, 20 + 20 kernels).
EXAMPLE_FIT = FitOptions(n_weights=20, n_speed_weights=20)
#: Height [m] of approach / retreat poses above a pick or seat pose.
CLEARANCE = 0.08
#: Nominal KPI targets (Table 4.4): heat-shield height and screw height [m] above their datum.
HEAT_SHIELD_HEIGHT = 0.011
SCREW_HEIGHT = 0.0223

#: Parts per headlight (Fig. 4.2): name -> (offset on the trolley [m], offset in the housing
#: [m], seat height above the housing datum [m]).
X07_PARTS: dict[str, tuple[tuple[float, float], tuple[float, float], float]] = {
    "lwr_drive": ((-0.06, 0.0), (-0.04, 0.03), 0.006),
    "heat_shield": ((0.0, 0.0), (0.0, 0.0), HEAT_SHIELD_HEIGHT),
    "bulb_holder": ((0.06, 0.0), (0.03, -0.03), 0.008),
}
X82_PARTS: dict[str, tuple[tuple[float, float], tuple[float, float], float]] = {
    "lwr_drive": ((-0.06, 0.04), (0.02, 0.02), 0.006),
}


def _above(pose: FloatArray, height: float = CLEARANCE) -> FloatArray:
    out = pose.copy()
    out[2] += height
    return out


#: Horizontal distance [m] from the flange's start position within which a trolley counts as
#: reachable for picking parts; farther trolleys are replaced by a tray beside the tool rack.
PICK_REACH = 0.6


@dataclass(frozen=True)
class ExampleGeometry:
    """Where the examples work, derived from the cell's components (world frame, [m]).

    Attributes
    ----------
    trolley : ndarray, shape (3,)
        Where the parts to insert wait: the nearest trolley (or fixture) when it is within
        :data:`PICK_REACH` of the flange's start position, else a tray 0.25 m beside the tool
        rack (toward the start position).
    housing : ndarray, shape (3,)
        Reference surface (datum) of the headlight housing held by the hexapods: above the
        centre of their couplings.
    round_part : ndarray, shape (3,)
        Screwing point on the round part on the rotary table: 8 cm from the table centre
        toward the robot, at the height of the table handle.
    orientation : ndarray, shape (4,)
        Flange orientation at the start configuration.
    base : ndarray, shape (2,)
        Estimated horizontal position of the robot base: ``status()["rail"]`` position along
        its axis from its ``origin`` (world origin when not given).
    home_xy : ndarray, shape (2,)
        Horizontal position of the flange at the start configuration.
    """

    trolley: FloatArray
    housing: FloatArray
    round_part: FloatArray
    orientation: FloatArray
    base: FloatArray
    home_xy: FloatArray

    def orientation_at(self, xyz: Any) -> FloatArray:
        """Start orientation turned about the world z axis by the azimuth of ``xyz`` seen from
        the base (as turning joint 1 would carry it): keeps the wrist away from its limits."""
        p = np.asarray(xyz, dtype=np.float64)
        home_az = math.atan2(self.home_xy[1] - self.base[1], self.home_xy[0] - self.base[0])
        az = math.atan2(p[1] - self.base[1], p[0] - self.base[0]) - home_az
        yaw = np.array([math.cos(az / 2), 0.0, 0.0, math.sin(az / 2)])
        return np.asarray(quaternion_multiply(yaw, self.orientation), dtype=np.float64)

    @classmethod
    def of(cls, cell: Cell) -> ExampleGeometry:
        """Geometry of ``cell`` (NotFound when it lacks hexapods, or both a trolley and a
        tool rack)."""
        comps = cell.components()
        home = np.asarray(cell.arm.state().tool_pose, dtype=np.float64)
        plates = [c for c in comps if c.kind == "hexapod"]
        stands = sorted((c for c in comps if c.kind in ("trolley", "fixture")),
                        key=lambda c: float(np.linalg.norm(c.coupling[:2] - home[:2])))
        slots = [c for c in comps if c.kind == "rack_slot"]
        if not plates or not (stands or slots):
            raise NotFound("the example sequences need hexapods for the housing and a trolley "
                           f"or a tool rack for the parts; the cell has "
                           f"{sorted({c.kind for c in comps})}")
        if stands and float(np.linalg.norm(stands[0].coupling[:2] - home[:2])) <= PICK_REACH:
            trolley = np.asarray(stands[0].coupling[:3], dtype=np.float64) + [0.0, 0.0, 0.02]
        else:
            rack = np.mean([c.coupling[:3] for c in slots], axis=0)
            side = np.array([home[0] - rack[0], 0.0, 0.0])
            side /= max(float(np.linalg.norm(side)), 1e-9)
            trolley = rack + 0.25 * side
        tops = np.array([c.coupling[:3] for c in plates], dtype=np.float64)
        housing = np.array([tops[:, 0].mean(), tops[:, 1].mean(), tops[:, 2].max() + 0.08])
        table = cell.status().get("table", {})
        centre = np.asarray(table.get("centre", [0.0, 0.0, 0.0]), dtype=np.float64)
        handle = next((c for c in comps if c.kind == "table_handle"), None)
        toward = home[:2] - centre[:2]
        norm = float(np.linalg.norm(toward))
        toward = toward / norm if norm > 1e-9 else np.array([1.0, 0.0])
        height = float(handle.coupling[2]) if handle is not None else centre[2] + 0.2
        round_part = np.array([*(centre[:2] + 0.08 * toward), height])
        rail = cell.status().get("rail", {})
        axis = np.asarray(rail.get("axis", [1.0, 0.0, 0.0]), dtype=np.float64)[:2]
        origin = np.asarray(rail.get("origin", [0.0, 0.0, 0.0]), dtype=np.float64)[:2]
        base = origin + float(rail.get("position", 0.0)) * axis
        return cls(trolley=trolley, housing=housing, round_part=round_part,
                   orientation=home[3:].copy(), base=base, home_xy=home[:2].copy())


def example_poses(geom: ExampleGeometry) -> dict[str, FloatArray]:
    """Every ``cartesian_pose`` skill of the examples, name -> pose (7,)."""
    poses: dict[str, FloatArray] = {}

    def _pose(xyz: Any) -> FloatArray:
        return np.concatenate([np.asarray(xyz, dtype=np.float64), geom.orientation_at(xyz)])

    for variant, parts, datum_xy in (("x07", X07_PARTS, (0.0, 0.0)),
                                     ("x82", X82_PARTS, (0.02, 0.01))):
        datum = geom.housing + [*datum_xy, 0.0]
        poses[f"{variant}_housing_datum"] = _pose(datum)
        for part, (on_trolley, in_housing, height) in parts.items():
            poses[f"{variant}_{part}_pick"] = _pose(geom.trolley + [*on_trolley, 0.0])
            poses[f"{variant}_{part}_seat"] = _pose(datum + [*in_housing, height])
    poses["x07_screw_datum"] = _pose(geom.housing + [0.04, -0.03, 0.0])
    poses["x07_screw_seat"] = _above(poses["x07_screw_datum"], SCREW_HEIGHT)
    poses["round_part_datum"] = _pose(geom.round_part)
    poses["round_part_screw"] = _above(poses["round_part_datum"], 0.01)
    return poses


def example_transfers(poses: dict[str, FloatArray]) -> dict[str, tuple[FloatArray, FloatArray]]:
    """AL-DMP transfer skills, name -> (start pose, goal pose): above the pick pose to above
    the seat pose of each part."""
    out: dict[str, tuple[FloatArray, FloatArray]] = {}
    for name in poses:
        if name.endswith("_pick"):
            stem = name[: -len("_pick")]
            out[f"{stem}_transfer"] = (_above(poses[name]), _above(poses[f"{stem}_seat"]))
    return out


def demonstration_path(q_start: FloatArray, q_goal: FloatArray, q_via: FloatArray,
                       duration: float, t: FloatArray) -> FloatArray:
    """A demonstrated transfer in joint space: the quadratic Bezier curve from ``q_start`` to
    ``q_goal`` (n_joints,) that passes through ``q_via`` at its middle, timed by the
    minimum-jerk polynomial s(t) (A.28), at rest at both ends. Returns q (K, n_joints)."""
    s = minimum_jerk([0.0], [1.0], duration, t).y[:, 0][:, None]
    control = 2.0 * q_via - 0.5 * (q_start + q_goal)
    return (1 - s) ** 2 * q_start + 2 * s * (1 - s) * control + s ** 2 * q_goal


def _run(cell: Cell, start: Callable[[], Any], timeout: float, what: str) -> None:
    motion = start()
    status = wait(motion, cell.clock, timeout, SAMPLE_PERIOD)
    if status is not MotionStatus.SUCCEEDED:
        err = motion.error
        raise err if err is not None else DeviceError(f"teaching: {what} did not finish "
                                                      f"({status.value})", device="arm")


def move_to(cell: Cell, pose: FloatArray, speed: float = 0.1) -> None:
    """Carry the flange to ``pose`` (7,) on a minimum-jerk line (blocking, through the clock)."""
    p0 = np.asarray(cell.arm.state().tool_pose, dtype=np.float64)
    d = float(np.linalg.norm(pose[:3] - p0[:3]))
    if d < 1e-6:
        return
    T = max(1.875 * d / speed, 0.5)
    t = np.linspace(0.0, T, max(int(T / 0.01), 2) + 1)
    poses = minimum_jerk_pose(p0, pose, T, t).pose
    _run(cell, lambda: cell.arm.follow_cartesian_trajectory(t, poses), 2 * T + 2, "move")


def move_joints_to(cell: Cell, q: FloatArray, duration: float = 3.0) -> None:
    """Carry the joints to ``q`` on a minimum-jerk profile (blocking, through the clock)."""
    q0 = np.asarray(cell.arm.state().q, dtype=np.float64)
    if float(np.max(np.abs(q - q0))) < 1e-6:
        return
    t = np.linspace(0.0, duration, int(duration / 0.01) + 1)
    traj = minimum_jerk(q0, q, duration, t).y
    _run(cell, lambda: cell.arm.follow_joint_trajectory(t, traj), 2 * duration + 2, "move")


def record_demonstration(cell: Cell, start: FloatArray, goal: FloatArray, home: FloatArray
                         ) -> tuple[FloatArray, FloatArray]:
    """Guide the arm from flange pose ``start`` to ``goal`` (7,) and record the joints.

    The arm is first carried to both poses from ``home`` (straight Cartesian lines) to find
    their joint configurations; the demonstration then goes from the start configuration to
    the goal configuration through a via configuration halfway between their midpoint and
    ``home`` (raised, clear of the fixtures), see :func:`demonstration_path`.

    Returns
    -------
    t : ndarray, shape (K,)
        Sample times from the start of the demonstration [s].
    q : ndarray, shape (K, n_joints)
        Joint positions [rad] read from ``arm.state()`` every :data:`SAMPLE_PERIOD`.
    """
    move_joints_to(cell, home)
    move_to(cell, goal)
    q_goal = np.array(cell.arm.state().q, dtype=np.float64)
    move_joints_to(cell, home)
    move_to(cell, start)
    q_start = np.array(cell.arm.state().q, dtype=np.float64)
    q_via = 0.5 * (0.5 * (q_start + q_goal) + home)
    span = float(np.max(np.abs(q_via - q_start)) + np.max(np.abs(q_goal - q_via)))
    duration = max(2.0, 1.875 * span / DEMO_JOINT_SPEED)
    tt = np.linspace(0.0, duration, int(duration / 0.01) + 1)
    motion = cell.arm.follow_joint_trajectory(tt, demonstration_path(q_start, q_goal, q_via,
                                                                      duration, tt))
    t0 = cell.clock.now()
    ts, qs = [0.0], [q_start]
    end = t0 + 2 * duration + 2
    while motion.status is MotionStatus.RUNNING and cell.clock.now() < end:
        cell.clock.sleep(SAMPLE_PERIOD)
        ts.append(cell.clock.now() - t0)
        qs.append(np.array(cell.arm.state().q, dtype=np.float64))
    if motion.status is not MotionStatus.SUCCEEDED:
        motion.cancel()
        err = motion.error
        raise err if err is not None else DeviceError("teaching: the demonstration did not "
                                                      "finish", device="arm")
    return np.asarray(ts), np.asarray(qs)


def _provenance(cell: Cell) -> Provenance:
    status = cell.status()
    state = {"tool": cell.tool_changer.state().attached,
             "rail_position": status.get("rail", {}).get("position"),
             "table_index": status.get("table", {}).get("index")}
    return Provenance.now("teach", robot=str(status.get("implementation", cell.name)),
                          cell_state=state)


def teach_example_skills(store: SkillStore, cell: Cell, *, overwrite: bool = False
                         ) -> list[str]:
    """Teach every skill the example behaviours use into ``store`` on ``cell``.

    Skills already in the store are kept (re-taught ones stay as the operator taught them)
    unless ``overwrite``. The arm must be free (nothing attached, no protective stop); it ends
    where it started.

    Returns
    -------
    list of str
        Names of the skills written.
    """
    have = set(store.names())
    written: list[str] = []

    def put(skill: Skill, demo: dict[str, Any] | None = None) -> None:
        if skill.name in have and not overwrite:
            return
        store.put(skill, overwrite=True, demonstration=demo)
        written.append(skill.name)

    home = np.asarray(cell.arm.state().q, dtype=np.float64)
    prov = _provenance(cell)
    put(Skill("home", "joint_pose", {"q": home.tolist()}, prov,
              description="start configuration of the examples (marked with button A)"))
    poses = example_poses(ExampleGeometry.of(cell))
    for name, pose in poses.items():
        put(Skill(name, "cartesian_pose", {"pose": pose.tolist()}, prov,
                  description="example pose near a cell component"))
    try:
        for name, (start, goal) in example_transfers(poses).items():
            if name in have and not overwrite:
                continue
            t, q = record_demonstration(cell, start, goal, home)
            # taught as an operator teaches (engine.operations.teach): fitted and checked,
            # then stored over the version found
            prepared = teach.prepare_demonstration(
                store, name, "aldmp", Demonstration.of_joints(t, q, source=f"demonstration of "
                                                                         f"{name}"),
                provenance=_provenance(cell), options=EXAMPLE_FIT,
                description="transfer over the via point (scripted demonstration)")
            existing = prepared.existing
            teach.commit(store, prepared, None if existing is None else existing.version)
            written.append(name)
    finally:
        move_joints_to(cell, home)
    return written
