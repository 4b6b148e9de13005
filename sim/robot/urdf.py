"""A URDF of the 7-DoF Franka Panda written for this project, as a deterministic string.

The kinematics come from the published modified-DH table (FCI spec): joint ``i``'s origin in link
``i-1`` is ``RotX(alpha_{i-1}) TransX(a_{i-1}) TransZ(d_i)``, i.e. ``xyz = (a, -sin(alpha) d,
cos(alpha) d)``, ``rpy = (alpha, 0, 0)``, and the joint turns about the child's z axis, so URDF
frame ``panda_linkN`` is DH frame N (the same origins as franka_ros' ``franka_arm.xacro``).
Limits are the datasheet values; link inertials are Gaz et al. 2019 (links 1-7). Collision and
visual geometry are simple cylinders and spheres (capsules = cylinder + two spheres), hand-fitted
and *assumed*. No meshes, so the string is self-contained and loads in PyBullet and Pinocchio.

Links: ``panda_link0`` (base) ... ``panda_link7``, ``panda_link8`` (flange, 0.107 m along z7,
fixed, massless), then with ``tool="tool_changer"`` the robot-side tool changer
``tool_changer`` (fixed on the flange, assumed 0.30 kg cylinder r 35 mm x 30 mm) and its mating
face ``tool_changer_face`` (the tool frame, 30 mm along the flange z axis, same axes).

No ``<dynamics>`` tags: the identified friction of Gaz et al. is a sigmoid model that URDF cannot
express (see ``RobotModel.friction_torques``), and PyBullet/Pinocchio should see the same rigid
bodies.

API
---
``panda_urdf(tool="tool_changer") -> str``; ``write_panda_urdf(directory, tool=...) -> Path``;
``tool_frame_name(tool) -> str``; constants ``BASE_LINK``, ``FLANGE_LINK``,
``TOOL_CHANGER_LINK``, ``TOOL_LINK``, ``TOOLS``, ``ROBOT_NAME``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Literal

from .errors import RobotError
from .params import DHRow, Inertial, PandaParams, Shape, panda_params

ROBOT_NAME = "panda"
BASE_LINK = "panda_link0"
FLANGE_LINK = "panda_link8"
TOOL_CHANGER_LINK = "tool_changer"
TOOL_LINK = "tool_changer_face"
TOOLS = ("tool_changer",)
"""Valid values of ``tool`` (besides ``None`` = bare flange)."""

Tool = Literal["tool_changer"] | None

_ZERO_INERTIAL = Inertial(mass=0.0, com=(0.0, 0.0, 0.0), inertia=(0.0,) * 6)


def _fmt(x: float) -> str:
    """Shortest round-trip text of ``x``; |x| < 1e-12 (e.g. cos(pi/2) residues) is written 0."""
    v = float(x)
    return repr(v) if abs(v) >= 1e-12 else "0"


def _vec(v: Sequence[float]) -> str:
    return " ".join(_fmt(x) for x in v)


def origin_from_dh(row: DHRow) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """URDF joint origin ``(xyz, rpy)`` of one modified-DH row at theta = 0.

    ``RotX(alpha) TransX(a) TransZ(d)`` = translation ``(a, -sin(alpha) d, cos(alpha) d)`` and
    rotation ``RotX(alpha)``, i.e. ``rpy = (alpha, 0, 0)``.
    """
    xyz = (row.a, -math.sin(row.alpha) * row.d, math.cos(row.alpha) * row.d)
    return xyz, (row.alpha, 0.0, 0.0)


def tool_frame_name(tool: Tool) -> str:
    """Link name of the tool frame: the tool changer's mating face, or the flange if no tool."""
    return TOOL_LINK if tool == "tool_changer" else FLANGE_LINK


def _check_tool(tool: object) -> None:
    if tool is not None and tool not in TOOLS:
        raise RobotError(f"Expected tool to be None or one of {TOOLS}, got {tool!r}")


def _inertial_xml(i: Inertial) -> list[str]:
    ixx, ixy, ixz, iyy, iyz, izz = i.inertia
    return [
        "    <inertial>",
        f'      <origin xyz="{_vec(i.com)}" rpy="0 0 0"/>',
        f'      <mass value="{_fmt(i.mass)}"/>',
        f'      <inertia ixx="{_fmt(ixx)}" ixy="{_fmt(ixy)}" ixz="{_fmt(ixz)}" iyy="{_fmt(iyy)}"'
        f' iyz="{_fmt(iyz)}" izz="{_fmt(izz)}"/>',
        "    </inertial>",
    ]


def _primitives(s: Shape) -> list[tuple[str, tuple[float, ...], tuple[float, ...]]]:
    """(geometry xml, xyz, rpy) of the URDF primitives that make up one shape."""
    a, b = s.start, s.end
    d = [b[k] - a[k] for k in range(3)]
    length = math.sqrt(sum(c * c for c in d))
    centre = tuple((a[k] + b[k]) / 2.0 for k in range(3))
    # Rz(yaw) Ry(pitch) maps z onto d / |d| (URDF rpy = fixed-axis roll, pitch, yaw).
    pitch = math.acos(max(-1.0, min(1.0, d[2] / length)))
    yaw = math.atan2(d[1], d[0]) if math.hypot(d[0], d[1]) > 1e-12 else 0.0
    cylinder = f'<cylinder radius="{_fmt(s.radius)}" length="{_fmt(length)}"/>'
    out: list[tuple[str, tuple[float, ...], tuple[float, ...]]] = [
        (cylinder, centre, (0.0, pitch, yaw))]
    if s.kind == "capsule":
        sphere = f'<sphere radius="{_fmt(s.radius)}"/>'
        out += [(sphere, tuple(a), (0.0, 0.0, 0.0)), (sphere, tuple(b), (0.0, 0.0, 0.0))]
    return out


def _shapes_xml(shapes: Sequence[Shape]) -> list[str]:
    lines: list[str] = []
    for s in shapes:
        for geometry, xyz, rpy in _primitives(s):
            origin = f'      <origin xyz="{_vec(xyz)}" rpy="{_vec(rpy)}"/>'
            lines += ["    <visual>", origin, f"      <geometry>{geometry}</geometry>",
                      f'      <material name="{s.colour}"/>', "    </visual>",
                      "    <collision>", origin, f"      <geometry>{geometry}</geometry>",
                      "    </collision>"]
    return lines


def _link_xml(name: str, inertial: Inertial, shapes: Sequence[Shape]) -> list[str]:
    return [f'  <link name="{name}">', *_inertial_xml(inertial), *_shapes_xml(shapes), "  </link>"]


def _fixed_joint_xml(name: str, parent: str, child: str, xyz: Sequence[float]) -> list[str]:
    return [f'  <joint name="{name}" type="fixed">', f'    <parent link="{parent}"/>',
            f'    <child link="{child}"/>', f'    <origin xyz="{_vec(xyz)}" rpy="0 0 0"/>',
            "  </joint>"]


def _tool_changer_inertial(p: PandaParams) -> Inertial:
    m, r, h = p.tool_changer_mass, p.tool_changer_radius, p.tool_changer_height
    ixx = m * (3.0 * r * r + h * h) / 12.0
    return Inertial(mass=m, com=(0.0, 0.0, h / 2.0), inertia=(ixx, 0.0, 0.0, ixx, 0.0,
                                                              m * r * r / 2.0))


def panda_urdf(tool: Tool = "tool_changer") -> str:
    """The Panda URDF as a string (byte-identical for equal arguments).

    Parameters
    ----------
    tool : {"tool_changer", None}
        What sits on the flange: the robot-side tool changer (default) or nothing.

    Returns
    -------
    str
        URDF XML. Link frames ``panda_linkN`` equal modified-DH frames N.
    """
    _check_tool(tool)
    p = panda_params()
    lines = ['<?xml version="1.0"?>', f'<robot name="{ROBOT_NAME}">']
    for name in sorted(p.colours):
        lines += [f'  <material name="{name}">',
                  f'    <color rgba="{_vec(p.colours[name])}"/>', "  </material>"]
    lines += _link_xml(BASE_LINK, p.base, p.shapes.get(BASE_LINK, ()))
    for i, (row, inertial) in enumerate(zip(p.dh, p.links, strict=True)):
        parent, child = f"panda_link{i}", f"panda_link{i + 1}"
        xyz, rpy = origin_from_dh(row)
        lines += [
            f'  <joint name="{p.joint_names[i]}" type="revolute">',
            f'    <parent link="{parent}"/>', f'    <child link="{child}"/>',
            f'    <origin xyz="{_vec(xyz)}" rpy="{_vec(rpy)}"/>', '    <axis xyz="0 0 1"/>',
            f'    <limit lower="{_fmt(p.lower[i])}" upper="{_fmt(p.upper[i])}"'
            f' effort="{_fmt(p.effort[i])}" velocity="{_fmt(p.velocity[i])}"/>',
            "  </joint>",
        ]
        lines += _link_xml(child, inertial, p.shapes.get(child, ()))
    lines += _fixed_joint_xml("panda_joint8", "panda_link7", FLANGE_LINK, (0.0, 0.0, p.flange_d))
    lines += _link_xml(FLANGE_LINK, _ZERO_INERTIAL, ())
    if tool == "tool_changer":
        body = Shape(kind="cylinder", start=(0.0, 0.0, 0.0),
                     end=(0.0, 0.0, p.tool_changer_height), radius=p.tool_changer_radius,
                     colour="steel")
        lines += _fixed_joint_xml("tool_changer_mount", FLANGE_LINK, TOOL_CHANGER_LINK,
                                  (0.0, 0.0, 0.0))
        lines += _link_xml(TOOL_CHANGER_LINK, _tool_changer_inertial(p), (body,))
        lines += _fixed_joint_xml("tool_changer_face_joint", TOOL_CHANGER_LINK, TOOL_LINK,
                                  (0.0, 0.0, p.tool_changer_height))
        lines += _link_xml(TOOL_LINK, _ZERO_INERTIAL, ())
    lines += ["</robot>", ""]
    return "\n".join(lines)


def write_panda_urdf(directory: str | Path, tool: Tool = "tool_changer") -> Path:
    """Write :func:`panda_urdf` into ``directory`` (which must exist) and return the file path.

    The file is ``panda.urdf`` (tool changer) or ``panda_flange.urdf`` (``tool=None``). Pass a
    directory the caller owns (a temporary or cache directory), never the working directory.
    """
    _check_tool(tool)
    directory = Path(directory)
    if not directory.is_dir():
        raise RobotError(f"Expected an existing directory to write the URDF into, got "
                         f"{str(directory)!r}; create it first (e.g. tempfile.mkdtemp())")
    path = directory / ("panda.urdf" if tool == "tool_changer" else "panda_flange.urdf")
    path.write_text(panda_urdf(tool), encoding="utf-8")
    return path
