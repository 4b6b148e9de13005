"""Build the cell's bodies in a :class:`~sim.cell.world.BulletWorld` from a :class:`CellConfig`.

Bodies (all without contacts, see :mod:`sim.cell.world`):

* **robot on the rail**: one multibody ``rail_base -> rail_carriage (prismatic, world x of the
  rail frame, limits [0, length]) -> carriage -> panda_link0 -> ... -> tool_changer_face``. The
  Panda part is the project's URDF (:func:`sim.robot.urdf.panda_urdf`), so the carriage is a
  real degree of freedom of the same Featherstone tree as the arm: with the flange latched to
  the anchor and the brakes released, the arm's joint motors move the carriage (2.1.4.1).
* **rotary table**: ``pedestal -> table_axis (revolute z) -> table_top -> table_handle`` (fixed,
  the handle coupling frame) (2.1.4.2).
* **hexapod top plates**: free single-link bodies (mass ``hexapods.plate_mass``); the braked
  legs are a fixed constraint to the world, the released legs carry no load (passive prismatic
  legs); their lengths and joint angles are computed from the plate pose with
  :mod:`sim.hexapod.kinematics` (2.1.4.3). Leg bodies are visual only (telescoping cylinders).
* tools, parts, trolleys, rack, fingertip station, housings and the frame: visual bodies.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np
import pybullet as p
from numpy.typing import NDArray

from engine.errors import BadInput
from sim.bullet_fields import JointInfo
from sim.conventions import pose7_from_transform
from sim.hexapod.geometry import HexapodGeometry
from sim.layout.geometry_shapes import load_mesh_pieces
from sim.layout.problem import LayoutProblem, load_problem
from sim.layout.solution import LayoutSolution, load_solution
from sim.layout.verify import top_plates
from sim.robot.bullet import BulletRobot
from sim.robot.urdf import panda_urdf
from skills.rotations import transform_from_pose

from .config import CellConfig, vector
from .poses import transform_from_euler, translation
from .world import BulletWorld

FloatArray = NDArray[np.float64]

STEEL = (0.55, 0.57, 0.6, 1.0)
DARK = (0.25, 0.26, 0.28, 1.0)
ORANGE = (0.93, 0.55, 0.15, 1.0)
BLUE = (0.2, 0.38, 0.7, 1.0)
GREEN = (0.3, 0.6, 0.35, 1.0)
FLOOR = (0.8, 0.8, 0.78, 1.0)
LEG = (0.75, 0.3, 0.25, 1.0)

#: Visual lengths of the two telescoping halves of a hexapod leg (m).
LEG_HALF = 0.17


def _carriage_urdf(length: float, mass: float) -> str:
    """The Panda URDF with the rail root link and the prismatic carriage in front of it."""
    urdf = panda_urdf("tool_changer")
    head, rest = urdf.split('<robot name="panda">', 1)
    i = mass * (0.3 ** 2 + 0.06 ** 2) / 12.0
    rail = f"""
  <link name="rail_base">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
  </link>
  <joint name="rail_carriage" type="prismatic">
    <parent link="rail_base"/>
    <child link="carriage"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="{length!r}" effort="100000" velocity="2"/>
  </joint>
  <link name="carriage">
    <inertial><origin xyz="0 0 -0.03" rpy="0 0 0"/><mass value="{mass!r}"/>
      <inertia ixx="{i!r}" ixy="0" ixz="0" iyy="{i!r}" iyz="0" izz="{i!r}"/></inertial>
    <visual><origin xyz="0 0 -0.03" rpy="0 0 0"/>
      <geometry><box size="0.34 0.3 0.06"/></geometry>
      <material name="carriage_blue"><color rgba="0.2 0.38 0.7 1"/></material></visual>
  </link>
  <joint name="carriage_mount" type="fixed">
    <parent link="carriage"/>
    <child link="panda_link0"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
"""
    return head + '<robot name="panda">' + rail + rest


def _table_urdf(radius: float, height: float, mass: float, handle: FloatArray) -> str:
    """Pedestal + revolute top + fixed handle frame; top-link frame at the top surface."""
    i_zz = 0.5 * mass * radius ** 2
    i_xx = mass * (3 * radius ** 2 + 0.03 ** 2) / 12.0
    hx, hy, hz, a, b, g = (float(v) for v in handle)
    return f"""<?xml version="1.0"?>
<robot name="rotary_table">
  <link name="pedestal">
    <inertial><origin xyz="0 0 0"/><mass value="0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
    <visual><origin xyz="0 0 {-height / 2!r}"/>
      <geometry><cylinder radius="0.09" length="{height!r}"/></geometry>
      <material name="ped"><color rgba="0.25 0.26 0.28 1"/></material></visual>
  </link>
  <joint name="table_axis" type="revolute">
    <parent link="pedestal"/><child link="table_top"/>
    <origin xyz="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-100" upper="100" effort="10000" velocity="5"/>
  </joint>
  <link name="table_top">
    <inertial><origin xyz="0 0 -0.015"/><mass value="{mass!r}"/>
      <inertia ixx="{i_xx!r}" ixy="0" ixz="0" iyy="{i_xx!r}" iyz="0" izz="{i_zz!r}"/></inertial>
    <visual><origin xyz="0 0 -0.015"/>
      <geometry><cylinder radius="{radius!r}" length="0.03"/></geometry>
      <material name="top"><color rgba="0.55 0.57 0.6 1"/></material></visual>
    <visual><origin xyz="{radius * 0.8!r} 0 0.002"/>
      <geometry><box size="0.04 0.02 0.004"/></geometry>
      <material name="mark"><color rgba="0.93 0.55 0.15 1"/></material></visual>
    <visual><origin xyz="{hx!r} {hy!r} {hz / 2!r}"/>
      <geometry><cylinder radius="0.03" length="{hz!r}"/></geometry>
      <material name="handle"><color rgba="0.93 0.55 0.15 1"/></material></visual>
  </link>
  <joint name="handle_mount" type="fixed">
    <parent link="table_top"/><child link="table_handle"/>
    <origin xyz="{hx!r} {hy!r} {hz!r}" rpy="{a!r} {b!r} {g!r}"/>
  </joint>
  <link name="table_handle">
    <inertial><origin xyz="0 0 0"/><mass value="0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
  </link>
</robot>
"""


def _load_urdf_text(world: BulletWorld, text: str, pose: FloatArray) -> int:
    with tempfile.TemporaryDirectory(prefix="adaptive-cell-scene-") as tmp:
        path = Path(tmp) / "body.urdf"
        path.write_text(text, encoding="utf-8")
        return world.load_urdf(path, pose, fixed=True)


@dataclass
class HexapodBodies:
    """One hexapod: name, geometry, ``base2world`` (4, 4), plate body, leg visual bodies."""

    name: str
    geometry: HexapodGeometry
    base2world: FloatArray
    plate: int
    legs: list[tuple[int, int]]
    coupling2plate: FloatArray

    @property
    def world2base(self) -> FloatArray:
        """(4, 4) inverse of ``base2world``."""
        return self._world2base

    def __post_init__(self) -> None:
        self._world2base: FloatArray = np.asarray(np.linalg.inv(self.base2world), dtype=np.float64)


@dataclass
class Scene:
    """Ids of everything :func:`build_scene` created (see the module docstring)."""

    robot: BulletRobot
    carriage_joint: int
    rail2world: FloatArray
    table: int
    table_joint: int
    table_handle_link: int
    table_centre2world: FloatArray
    hexapods: list[HexapodBodies]
    layout2world: FloatArray
    problem: LayoutProblem
    solution: LayoutSolution
    tops: FloatArray
    tools: dict[str, int]
    parts: dict[str, int]
    housings: dict[str, int]
    housing_meshes: dict[str, str] = field(default_factory=dict)


def mesh_file(name: str) -> str:
    """Path of a shipped headlight mesh (``x07.stl``/``x82.stl``)."""
    return str(resources.files("sim.layout.data").joinpath(name))


def _obj_text(mesh: str, name: str) -> str:
    """Wavefront OBJ of a (multi-solid ASCII) STL; PyBullet's STL reader rejects those."""
    lines = []
    offset = 1
    for piece in load_mesh_pieces(mesh, name):
        lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in piece.vertices]
        lines += [f"f {a + offset} {b + offset} {c + offset}" for a, b, c in piece.faces]
        offset += len(piece.vertices)
    return "\n".join(lines) + "\n"


def _leg_bodies(world: BulletWorld) -> list[tuple[int, int]]:
    out = []
    for _ in range(6):
        lower = world.body("cylinder", (0.016, LEG_HALF), np.array([0, 0, -5, 1, 0, 0, 0.0]),
                           LEG, offset=(0.0, 0.0, LEG_HALF / 2))
        upper = world.body("cylinder", (0.009, LEG_HALF), np.array([0, 0, -5, 1, 0, 0, 0.0]),
                           STEEL, offset=(0.0, 0.0, -LEG_HALF / 2))
        out.append((lower, upper))
    return out


def _static_scenery(world: BulletWorld, cfg: CellConfig) -> None:
    fr = cfg.section("frame")
    lo, hi = np.asarray(fr["lower"], float), np.asarray(fr["upper"], float)
    b = float(fr["beam"]) / 2
    centre = 0.5 * (lo + hi)
    world.body("box", (0.5 * (hi[0] - lo[0]), 0.5 * (hi[1] - lo[1]), 0.005),
               np.array([centre[0], centre[1], -0.005, 1, 0, 0, 0]), FLOOR)
    for x in (lo[0], hi[0]):
        for y in (lo[1], hi[1]):
            world.body("box", (b, b, 0.5 * hi[2]), np.array([x, y, 0.5 * hi[2], 1, 0, 0, 0]),
                       STEEL)
        world.body("box", (b, 0.5 * (hi[1] - lo[1]), b),
                   np.array([x, centre[1], hi[2], 1, 0, 0, 0]), STEEL)
    for y in (lo[1], hi[1]):
        world.body("box", (0.5 * (hi[0] - lo[0]), b, b),
                   np.array([centre[0], y, hi[2], 1, 0, 0, 0]), STEEL)


def _rail_scenery(world: BulletWorld, cfg: CellConfig, rail2world: FloatArray) -> None:
    rail = cfg.section("rail")
    length = float(rail["length"])
    top = rail2world @ translation([0.5 * length, 0.0, -0.075])
    world.body("box", (0.5 * length + 0.2, 0.12, 0.015), pose7_from_transform(top), DARK)
    z = float(rail2world[2, 3]) - 0.09
    stand = rail2world @ translation([0.5 * length, 0.0, -0.09 - 0.5 * z])
    world.body("box", (0.5 * length + 0.2, 0.2, 0.5 * z), pose7_from_transform(stand), STEEL)
    anchor = transform_from_euler(rail["anchor"])
    post_h = float(anchor[2, 3])
    world.body("box", (0.04, 0.04, 0.5 * post_h),
               np.array([anchor[0, 3], anchor[1, 3], 0.5 * post_h, 1, 0, 0, 0]), DARK)
    world.body("cylinder", (0.035, 0.03),
               np.array([anchor[0, 3], anchor[1, 3], post_h - 0.015, 1, 0, 0, 0]), ORANGE)


def _tools(world: BulletWorld, cfg: CellConfig) -> dict[str, int]:
    out = {}
    for t in cfg.tools:
        pose = pose7_from_transform(transform_from_euler(t.slot))
        if t.kind == "gripper":
            out[t.name] = world.body("box", (0.04, 0.06, 0.045), pose, DARK,
                                     offset=(0.0, 0.0, 0.045))
        else:
            out[t.name] = world.body("cylinder", (0.03, 0.16), pose, GREEN,
                                     offset=(0.0, 0.0, 0.08))
    slots = [transform_from_euler(t.slot) for t in cfg.tools]
    xs = [s[0, 3] for s in slots]
    y, z = slots[0][1, 3] + 0.08, min(s[2, 3] for s in slots) - 0.12
    world.body("box", (0.5 * (max(xs) - min(xs)) + 0.1, 0.03, 0.02),
               np.array([0.5 * (max(xs) + min(xs)), y, z, 1, 0, 0, 0]), STEEL)
    world.body("box", (0.03, 0.03, 0.5 * z), np.array([0.5 * (max(xs) + min(xs)), y, 0.5 * z,
                                                        1, 0, 0, 0]), STEEL)
    fs = transform_from_euler(cfg.section("fingertip_station")["pose"])
    world.body("box", (0.05, 0.05, 0.5 * (fs[2, 3] - 0.1)),
               np.array([fs[0, 3], fs[1, 3], 0.5 * (fs[2, 3] - 0.1), 1, 0, 0, 0]), ORANGE)
    return out


def _trolleys(world: BulletWorld, cfg: CellConfig) -> dict[str, int]:
    parts = {}
    for tr in cfg.trolleys:
        T = transform_from_euler(tr.pose)
        world.body("box", (0.3, 0.22, 0.4), pose7_from_transform(T @ translation([0, 0, 0.4])),
                   BLUE)
        for pt in tr.parts:
            G = transform_from_euler(pt.grasp)
            parts[pt.name] = world.body("box", (0.5 * pt.width, 0.02, 0.02),
                                        pose7_from_transform(G), ORANGE,
                                        offset=(0.0, 0.0, 0.02))
    return parts


def build_scene(world: BulletWorld, cfg: CellConfig) -> Scene:
    """Create every body of the cell at its configured initial state."""
    _static_scenery(world, cfg)
    rail = cfg.section("rail")
    rail2world = transform_from_euler(rail["origin"])
    _rail_scenery(world, cfg, rail2world)
    body = _load_urdf_text(world, _carriage_urdf(float(rail["length"]),
                                                 float(rail["carriage_mass"])),
                           pose7_from_transform(rail2world))
    robot = BulletRobot(world.client_id, body, "tool_changer")
    carriage_joint = robot.link_indices["carriage"]
    table = cfg.section("table")
    centre = vector(table["centre"], "table.centre", 3)
    table2world = translation(centre)
    tbody = _load_urdf_text(world, _table_urdf(float(table["radius"]), float(centre[2]),
                                               float(table["mass"]),
                                               vector(table["handle"], "table.handle", 6)),
                            pose7_from_transform(table2world))
    infos = [JointInfo.of(p.getJointInfo(tbody, j, physicsClientId=world.client_id))
             for j in range(p.getNumJoints(tbody, physicsClientId=world.client_id))]
    table_joint = next(i.joint_index for i in infos if i.name == "table_axis")
    handle_link = next(i.joint_index for i in infos if i.link_name == "table_handle")
    hexa = cfg.section("hexapods")
    problem = load_problem(cfg.problem_path)
    solution = load_solution(cfg.solution_path)
    if solution.hexapod_names != [h.name for h in problem.hexapods]:
        raise BadInput(f"cell.yaml: hexapods.solution names hexapods {solution.hexapod_names} "
                       f"but the problem has {[h.name for h in problem.hexapods]}")
    layout2world = transform_from_euler(hexa["origin"])
    tops = top_plates(problem, solution.bases, solution.workpieces, solution.theta)
    if hexa["workpiece"] not in solution.workpiece_names:
        raise BadInput(f"cell.yaml: hexapods.workpiece: expected one of "
                       f"{solution.workpiece_names}, got {hexa['workpiece']!r}")
    j = solution.workpiece_names.index(hexa["workpiece"])
    coupling = transform_from_euler(hexa["coupling"])
    hexapods = []
    for i, h in enumerate(problem.hexapods):
        g = h.geometry
        base2world = layout2world @ transform_from_pose(solution.bases[i])
        world.body("cylinder", (g.base_plate_radius, 0.02),
                   pose7_from_transform(base2world @ translation([0, 0, -0.01])), DARK)
        plate = world.body("cylinder", (g.top_plate_radius, 0.02),
                           pose7_from_transform(base2world @ tops[j, i]), STEEL,
                           mass=float(hexa["plate_mass"]))
        hexapods.append(HexapodBodies(h.name, g, base2world, plate, _leg_bodies(world),
                                      coupling))
    housings = {}
    meshes = {}
    with tempfile.TemporaryDirectory(prefix="adaptive-cell-mesh-") as tmp:
        for w in problem.workpieces:
            mesh = str(w.mesh) if w.mesh is not None else mesh_file(f"{w.name.lower()}.stl")
            meshes[w.name] = mesh
            obj = Path(tmp) / f"{w.name}.obj"
            obj.write_text(_obj_text(mesh, w.name), encoding="utf-8")
            housings[w.name] = world.body("mesh", (), np.array([0, 0, -5, 1, 0, 0, 0.0]),
                                          (0.86, 0.86, 0.9, 1.0), mesh=str(obj))
    return Scene(robot, carriage_joint, rail2world, tbody, table_joint, handle_link,
                 table2world, hexapods, layout2world, problem, solution, tops,
                 _tools(world, cfg), _trolleys(world, cfg), housings, meshes)
