"""The Panda's published numbers, loaded once from the package file ``sim/robot/data/panda.yaml``.

:func:`panda_params` returns a frozen :class:`PandaParams` (cached; the file is read through
:mod:`importlib.resources`, never relative to the working directory). The file keeps the sources
(FCI spec, Gaz et al. 2019, franka_ros) next to the numbers; values marked ``assumed`` there
(tool changer, collision shapes) are this project's choices, not published data.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from importlib import resources
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

N_JOINTS = 7
"""Number of actuated joints of the Panda."""


@dataclass(frozen=True)
class DHRow:
    """One modified-DH (Craig) row ``(a_{i-1}, alpha_{i-1}, d_i)``; theta_i is the joint angle."""

    a: float
    alpha: float
    d: float


@dataclass(frozen=True)
class Inertial:
    """Rigid-body inertial of one link.

    Attributes
    ----------
    mass : float
        kg.
    com : tuple of 3 floats
        Centre of mass in the link frame, m.
    inertia : tuple of 6 floats
        ``(ixx, ixy, ixz, iyy, iyz, izz)`` in kg m^2 about the COM, axes parallel to the link frame
        (URDF convention: tensor entries, i.e. ``ixy = -integral x y dm``).
    """

    mass: float
    com: tuple[float, float, float]
    inertia: tuple[float, float, float, float, float, float]

    def matrix(self) -> FloatArray:
        """The 3x3 inertia tensor about the COM, kg m^2."""
        ixx, ixy, ixz, iyy, iyz, izz = self.inertia
        return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


@dataclass(frozen=True)
class Shape:
    """A simple collision/visual primitive in a link frame (assumed geometry).

    ``kind`` is ``"cylinder"`` or ``"capsule"``; the axis runs from ``start`` to ``end`` (m).
    """

    kind: str
    start: tuple[float, float, float]
    end: tuple[float, float, float]
    radius: float
    colour: str


@dataclass(frozen=True)
class PandaParams:
    """Everything the URDF generator and the limit checks need.

    Attributes
    ----------
    joint_names : tuple of 7 str
    dh : tuple of 7 DHRow
        Modified-DH rows of joints 1..7 (FCI spec).
    flange_d : float
        Offset of the flange along z7, m (0.107).
    urdf_origins : tuple of 8 (xyz, rpy)
        franka_ros joint origins of joints 1..8 (8 = flange); used only to cross-check ``dh``.
    lower, upper, velocity, acceleration, jerk, effort, effort_rate : ndarray, shape (7,)
        Datasheet joint limits (rad, rad/s, rad/s^2, rad/s^3, Nm, Nm/s).
    home : ndarray, shape (7,)
        The "ready" configuration, rad.
    links : tuple of 7 Inertial
        Gaz et al. 2019 inertials of links 1..7.
    base : Inertial
        franka_ros link0 inertial (unverified).
    friction_phi : ndarray, shape (3, 7)
        Gaz et al. friction parameters phi1, phi2, phi3 per joint.
    tool_changer_radius, tool_changer_height, tool_changer_mass : float
        Assumed robot-side tool changer (m, m, kg).
    colours : dict of str to tuple of 4 floats
        RGBA colours by name.
    shapes : dict of str to tuple of Shape
        Assumed primitives per link name.
    """

    joint_names: tuple[str, ...]
    dh: tuple[DHRow, ...]
    flange_d: float
    urdf_origins: tuple[tuple[tuple[float, ...], tuple[float, ...]], ...]
    lower: FloatArray
    upper: FloatArray
    velocity: FloatArray
    acceleration: FloatArray
    jerk: FloatArray
    effort: FloatArray
    effort_rate: FloatArray
    home: FloatArray
    links: tuple[Inertial, ...]
    base: Inertial
    friction_phi: FloatArray
    tool_changer_radius: float
    tool_changer_height: float
    tool_changer_mass: float
    colours: dict[str, tuple[float, ...]]
    shapes: dict[str, tuple[Shape, ...]]


def _vec3(v: Any) -> tuple[float, float, float]:
    return float(v[0]), float(v[1]), float(v[2])


def _inertial(d: dict[str, Any]) -> Inertial:
    i = d["inertia"]
    return Inertial(mass=float(d["mass"]), com=_vec3(d["com"]),
                    inertia=(float(i["ixx"]), float(i["ixy"]), float(i["ixz"]),
                             float(i["iyy"]), float(i["iyz"]), float(i["izz"])))


def _column(rows: list[dict[str, Any]], key: str) -> FloatArray:
    return np.array([float(r[key]) for r in rows])


def params_from_dict(raw: dict[str, Any]) -> PandaParams:
    """Build :class:`PandaParams` from the parsed YAML document (see ``data/panda.yaml``)."""
    joints = raw["joints"]["rows"]
    fr = raw["friction"]
    tc = raw["tool_changer"]
    shapes = {
        link: tuple(Shape(kind=str(s["kind"]), start=_vec3(s["from"]), end=_vec3(s["to"]),
                          radius=float(s["radius"]), colour=str(s["colour"])) for s in items)
        for link, items in raw["shapes"]["links"].items()
    }
    return PandaParams(
        joint_names=tuple(str(r["name"]) for r in joints),
        dh=tuple(DHRow(a=float(r["a"]), alpha=float(r["alpha"]), d=float(r["d"]))
                 for r in raw["dh_modified"]["rows"]),
        flange_d=float(raw["dh_modified"]["flange"]["d"]),
        urdf_origins=tuple((tuple(map(float, r["xyz"])), tuple(map(float, r["rpy"])))
                           for r in raw["urdf_joint_origins"]["rows"]),
        lower=_column(joints, "lower"), upper=_column(joints, "upper"),
        velocity=_column(joints, "velocity"), acceleration=_column(joints, "acceleration"),
        jerk=_column(joints, "jerk"), effort=_column(joints, "effort"),
        effort_rate=_column(joints, "effort_rate"),
        home=np.array([float(v) for v in raw["home"]["q"]]),
        links=tuple(_inertial(r) for r in raw["links"]["rows"]),
        base=_inertial(raw["base_link"]),
        friction_phi=np.array([fr["phi1"], fr["phi2"], fr["phi3"]], dtype=np.float64),
        tool_changer_radius=float(tc["radius"]), tool_changer_height=float(tc["height"]),
        tool_changer_mass=float(tc["mass"]),
        colours={k: tuple(float(c) for c in v) for k, v in raw["colours"].items()},
        shapes=shapes,
    )


def panda_yaml_text() -> str:
    """The text of the packaged ``panda.yaml``."""
    return resources.files("sim.robot.data").joinpath("panda.yaml").read_text(encoding="utf-8")


@cache
def panda_params() -> PandaParams:
    """The packaged Panda parameters (parsed once per process)."""
    params = params_from_dict(yaml.safe_load(panda_yaml_text()))
    for arr in (params.lower, params.upper, params.velocity, params.acceleration, params.jerk,
                params.effort, params.effort_rate, params.home, params.friction_phi):
        arr.setflags(write=False)
    return params
