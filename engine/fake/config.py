"""Configuration of the scripted fake cell: a small frozen dataclass and a default layout.

All poses are ``[x, y, z, qw, qx, qy, qz]`` in the cell's world frame [m]. A coupling pose is
where the tool-changer flange must be to latch; its z axis points into the part (the default
couplings face down, ``q = [0, 1, 0, 0]``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from ..errors import BadInput

Pose = tuple[float, float, float, float, float, float, float]
Vec3 = tuple[float, float, float]
DOWN: tuple[float, float, float, float] = (0.0, 1.0, 0.0, 0.0)


def _down(x: float, y: float, z: float) -> Pose:
    return (x, y, z, *DOWN)


@dataclass(frozen=True)
class FakeHexapodConfig:
    """One passive hexapod (a Stewart platform with braked legs).

    Attributes
    ----------
    name : str
    base_pose : Pose
        Base-plate frame in the world.
    top_pose : Pose
        Initial top-plate pose in the world.
    top2coupling : Pose
        Coupling pose in the top-plate frame.
    base_radius, top_radius : float
        Radii of the leg anchor circles [m].
    leg_min, leg_max : float
        Leg length limits [m]; 0 means "neutral length -/+ ``stroke``".
    stroke : float
        Half the leg travel [m] when the limits are derived from the neutral pose.
    """

    name: str
    base_pose: Pose
    top_pose: Pose
    top2coupling: Pose = (0.0, 0.0, 0.03, *DOWN)
    base_radius: float = 0.12
    top_radius: float = 0.08
    leg_min: float = 0.0
    leg_max: float = 0.0
    stroke: float = 0.04


@dataclass(frozen=True)
class FakeToolConfig:
    """A tool docked in its rack slot at start.

    Attributes
    ----------
    name : str
        Tool (and component) name.
    kind : {"gripper", "screwdriver"}
    slot : str
        Name of its rack slot.
    slot_pose : Pose
        Coupling pose of the docked tool (= where the flange picks it).
    """

    name: str
    kind: Literal["gripper", "screwdriver"]
    slot: str
    slot_pose: Pose


@dataclass(frozen=True)
class FakeFixedConfig:
    """A fixed component (trolley, fixture) the robot can latch onto for calibration."""

    name: str
    kind: Literal["fixture", "trolley"]
    pose: Pose


@dataclass(frozen=True)
class FakePartConfig:
    """A part the gripper can hold: centre pose and width across the fingers [m]."""

    name: str
    pose: Pose
    width: float = 0.04


@dataclass(frozen=True)
class FakeCellConfig:
    """Everything the fake cell is built from (see :func:`default_fake_cell_config`).

    Attributes
    ----------
    rail_origin, rail_axis : Vec3
        Robot-base position at rail position 0 and the unit direction of travel.
    rail_range : (float, float)
        Carriage travel [m]; reaching an end during a push is a protective stop.
    rail_position : float
        Initial carriage position [m].
    rail_anchor : Pose
        Fixed anchor coupling the robot latches to for pushing.
    table_centre, table_axis : Vec3
        A point on the table's rotation axis and its unit direction.
    table_handle : Pose
        Handle coupling at table angle 0.
    index_angles : tuple of float
        Angles [rad] where the plungers can engage; the table starts at ``table_angle``.
    index_tolerance : float
        How close [rad] to an index angle counts as "at the index".
    latch_tolerance : (float, float)
        Position [m] and angle [rad] within which a coupling is aligned for locking.
    drag_tolerance : (float, float)
        Position [m] and angle [rad] deviation from a passive part's guide (rail, table
        bearing) beyond which a push becomes a protective stop (torque limit).
    step : float
        Largest internal integration step [s].
    """

    name: str = "fake-cell"
    rail_origin: Vec3 = (0.0, 0.0, 0.0)
    rail_axis: Vec3 = (1.0, 0.0, 0.0)
    rail_range: tuple[float, float] = (0.0, 0.8)
    rail_position: float = 0.3
    rail_anchor: Pose = _down(1.0, 0.35, 0.35)
    table_centre: Vec3 = (0.8, -0.45, 0.0)
    table_axis: Vec3 = (0.0, 0.0, 1.0)
    table_handle: Pose = _down(1.05, -0.45, 0.3)
    index_angles: tuple[float, ...] = (-np.pi / 2, 0.0, np.pi / 2)
    table_angle: float = 0.0
    index_tolerance: float = 0.01
    hexapods: tuple[FakeHexapodConfig, ...] = ()
    tools: tuple[FakeToolConfig, ...] = ()
    fixed: tuple[FakeFixedConfig, ...] = ()
    parts: tuple[FakePartConfig, ...] = ()
    fingertip_station: Pose = _down(0.35, 0.45, 0.3)
    fingertip_sets: tuple[str, ...] = ("standard", "x07", "x82")
    fingertips: str = "standard"
    gripper_max_width: float = 0.08
    latch_tolerance: tuple[float, float] = (0.005, 0.05)
    drag_tolerance: tuple[float, float] = (0.003, 0.03)
    step: float = 0.01

    def __post_init__(self) -> None:
        lo, hi = self.rail_range
        problems = []
        if not lo < hi or not lo <= self.rail_position <= hi:
            problems.append(f"rail_range {self.rail_range} must be increasing and contain "
                            f"rail_position {self.rail_position}")
        if np.linalg.norm(self.rail_axis) < 1e-9 or np.linalg.norm(self.table_axis) < 1e-9:
            problems.append("rail_axis and table_axis must be non-zero")
        if not self.index_angles:
            problems.append("index_angles must list at least one angle")
        names = (["rail_anchor", "table_handle", "fingertip_station"]
                 + [h.name for h in self.hexapods] + [t.name for t in self.tools]
                 + [t.slot for t in self.tools] + [f.name for f in self.fixed])
        dupes = sorted({n for n in names if names.count(n) > 1})
        if dupes:
            problems.append(f"component names must be unique, repeated: {dupes}")
        if self.fingertips not in self.fingertip_sets:
            problems.append(f"fingertips {self.fingertips!r} is not in {self.fingertip_sets}")
        if self.step <= 0.0:
            problems.append(f"step must be > 0 s, got {self.step}")
        if problems:
            raise BadInput("Invalid fake cell configuration: " + "; ".join(problems))


def default_fake_cell_config() -> FakeCellConfig:
    """The default layout: rail, 3-index table, hexapods H1 and H2, gripper and screwdriver in
    the rack, a fingertip station, one trolley and one part (X07)."""
    return FakeCellConfig(
        hexapods=(
            FakeHexapodConfig("H1", (1.1, 0.2, 0.0, 1.0, 0.0, 0.0, 0.0),
                              (1.1, 0.2, 0.22, 1.0, 0.0, 0.0, 0.0)),
            FakeHexapodConfig("H2", (1.1, -0.15, 0.0, 1.0, 0.0, 0.0, 0.0),
                              (1.1, -0.15, 0.22, 1.0, 0.0, 0.0, 0.0)),
        ),
        tools=(
            FakeToolConfig("gripper", "gripper", "slot_gripper", _down(0.5, 0.45, 0.3)),
            FakeToolConfig("screwdriver", "screwdriver", "slot_screwdriver",
                           _down(0.65, 0.45, 0.3)),
        ),
        fixed=(FakeFixedConfig("trolley", "trolley", _down(0.6, -0.3, 0.25)),),
        parts=(FakePartConfig("X07", (0.45, -0.25, 0.2, 1.0, 0.0, 0.0, 0.0), 0.04),),
    )
