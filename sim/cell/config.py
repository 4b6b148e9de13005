"""The simulated cell's description, ``cell.yaml``: schema, defaults and parsing.

Every pose in the file is an Euler pose ``[x, y, z, a, b, g]`` (m, rad, R = Rx(a) Ry(b) Rz(g),
thesis A.4) in the world frame unless the key says otherwise. A *coupling* pose is where the
robot's tool frame (the tool-changer mating face) must be to latch: its z axis points from the
flange into the part, so a part latched from above has ``a = pi``.

Layout of the default cell (world: z up, origin on the floor under the rail's start)::

    frame        steel-beam frame around everything (visual)
    rail         along world x at the carriage height; the robot base rides on the carriage;
                 the fixed rail anchor (a tool-changer part) stands beside the rail (2.1.4.1)
    table        passive rotary table with index angles and a handle on its top (2.1.4.2)
    hexapods     three passive hexapods placed from a layout solution (the headlight example
                 of thesis 4.2.3, shipped as ``sim/cell/data/headlights_*``) (2.1.4.3)
    tools        tool rack with the gripper and the screwdriver; fingertip station (2.1.3)
    trolleys     part trolleys with parts for the gripper; the X82 housing waits on one
    housings     the two headlight housings X07 (on the hexapods) and X82

Relative file names (layout problem and solution) are resolved next to ``cell.yaml``; the
value ``builtin`` means the shipped headlight example.

Deprecated keys (older files keep loading; the merged document, ``CellConfig.to_dict`` and
what ``cell init`` writes, has only the new key):

==========================  ===================================================================
old key                     read as
==========================  ===================================================================
calibration.pose_noise      ``variation.calibration.frames`` (1-sigma [m] of each component's
                            nominal frame against its true coupling; :mod:`sim.cell.variation`
                            has one source of calibration error). Giving both with different
                            values is an error naming them; delete ``calibration:``.
==========================  ===================================================================

API
---
``default_config_dict() -> dict``; ``parse_config(d, base_dir=None) -> CellConfig``;
``load_config(path) -> CellConfig``; ``config_yaml(d) -> str``; ``CellConfig.to_dict()``;
``variation_config(cfg) -> VariationConfig`` (the ``variation:`` section, Run@Rate tolerances
and noise: :mod:`sim.cell.variation`);
``with_solution(cfg, solution, folder) -> CellConfig`` (the hexapods placed from a layout
solution other than ``hexapods.solution``, e.g. the accepted one in the store).
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray

from engine.errors import BadInput
from sim.layout.reading import EXPONENT_NUMBER

from .variation import DEFAULT_VARIATION, VariationConfig, parse_variation

FloatArray = NDArray[np.float64]

PI = math.pi

#: Default cell description (plain YAML types). ``cell init`` writes exactly this.
DEFAULTS: dict[str, Any] = {
    "name": "headlight-cell",
    "physics": {
        "time_step": 0.01,            # s, fixed physics step of the dynamic mode
        "solver_iterations": 20,
        "kinematic_free_space": True,  # kinematic playback while nothing passive is coupled
    },
    "latch": {"position_tolerance": 0.005, "angle_tolerance": 0.05, "max_force": 20000.0},
    "frame": {"lower": [-0.7, -1.0, 0.0], "upper": [1.6, 1.1, 2.0], "beam": 0.08},
    "robot": {"home": [0.0, -0.5, 0.0, -2.2, 0.0, 1.7, 0.785]},
    "rail": {
        "origin": [0.0, 0.0, 0.75, 0.0, 0.0, 0.0],   # carriage top at position 0; x = rail axis
        "length": 1.0,                             # m, positions [0, length]
        "position": 0.55,
        "stations": None,                          # m, where the carriage rests; None: position
        "carriage_mass": 15.0,                     # kg (assumed)
        "friction": 30.0,                          # N, released carriage (assumed)
        "brake_force": 4000.0,                     # N, holding force of the brakes (assumed)
        "anchor": [0.40, -0.48, 0.90, PI, 0.0, 0.0],  # coupling of the fixed anchor
    },
    "table": {
        "centre": [0.92, -0.42, 0.62],             # top surface centre at angle 0
        "radius": 0.22,
        "mass": 8.0,
        "handle": [0.14, 0.0, 0.06, PI, 0.0, PI],   # coupling in the table-top frame
        "indices": [0.0, PI / 2, PI],              # rad
        "index_tolerance": 0.003,                  # rad, plungers find the hole within this
        "index": 0,
        "friction": 1.0,                           # N m, released (assumed)
        "plunger_torque": 2000.0,                  # N m, holding torque (assumed)
    },
    "hexapods": {
        "problem": "builtin",
        "solution": "builtin",
        "origin": [0.55, 0.40, 0.45, 0.0, 0.0, PI / 6],  # layout frame in the world
        "workpiece": "X07",                         # current top-plate configuration
        "plate_mass": 2.5,
        "coupling": [0.0, 0.0, 0.0, PI, 0.0, 0.0],   # top-plate coupling in the plate frame
    },
    "tools": [
        {"name": "gripper", "kind": "gripper", "slot": [0.02, -0.42, 0.95, PI, 0.0, 0.0],
         "fingertips": "standard"},
        {"name": "screwdriver", "kind": "screwdriver",
         "slot": [0.17, -0.42, 0.95, PI, 0.0, 0.0]},
    ],
    "fingertip_station": {"pose": [-0.12, -0.36, 0.90, PI, 0.0, 0.0],
                          "sets": ["standard", "wide", "pin"]},
    "trolleys": [
        {"name": "trolley1", "pose": [-0.45, -0.25, 0.0, 0.0, 0.0, PI / 2],
         "parts": [{"name": "lwr_drive", "grasp": [-0.30, -0.32, 0.86, PI, 0.0, 0.0],
                    "width": 0.03},
                   {"name": "bulb_holder", "grasp": [-0.30, -0.18, 0.86, PI, 0.0, 0.0],
                    "width": 0.025}]},
        {"name": "trolley2", "pose": [-0.45, 0.42, 0.0, 0.0, 0.0, PI / 2], "parts": []},
    ],
    "housings": {"X07": "hexapods", "X82": "trolley2"},
    "screwdriver": {"stiffness": 4.0},             # N m per rad after the head seats (assumed)
    # Run@Rate tolerances and noise, per source (sim/cell/variation.py lists each magnitude
    # and where it comes from); `enabled: false` switches a source off.
    "variation": copy.deepcopy(DEFAULT_VARIATION),
}


@dataclass(frozen=True)
class PhysicsConfig:
    """Fixed time step (s), solver iterations and the kinematic fast path switch."""

    time_step: float
    solver_iterations: int
    kinematic_free_space: bool


@dataclass(frozen=True)
class ToolConfig:
    """A tool in the rack: name, kind (``gripper``/``screwdriver``), slot coupling (6,)."""

    name: str
    kind: str
    slot: FloatArray
    fingertips: str = ""


@dataclass(frozen=True)
class PartConfig:
    """A part on a trolley: where the gripper's tool frame must be to grasp it, its width."""

    name: str
    grasp: FloatArray
    width: float


@dataclass(frozen=True)
class TrolleyConfig:
    """A part trolley (pose of its floor frame) and its parts."""

    name: str
    pose: FloatArray
    parts: tuple[PartConfig, ...]


@dataclass(frozen=True)
class CellConfig:
    """Parsed ``cell.yaml`` (see the module docstring); ``raw`` keeps the merged mapping."""

    name: str
    physics: PhysicsConfig
    raw: dict[str, Any]
    base_dir: Path | None
    tools: tuple[ToolConfig, ...]
    trolleys: tuple[TrolleyConfig, ...]
    problem_path: Path
    solution_path: Path
    extra: dict[str, Any] = field(default_factory=dict)

    def section(self, key: str) -> dict[str, Any]:
        """A top-level mapping of the merged document."""
        value: dict[str, Any] = self.raw[key]
        return value

    def to_dict(self) -> dict[str, Any]:
        """The merged document (plain YAML types)."""
        return copy.deepcopy(self.raw)


def default_config_dict() -> dict[str, Any]:
    """A deep copy of :data:`DEFAULTS`."""
    return copy.deepcopy(DEFAULTS)


def config_yaml(d: dict[str, Any] | None = None) -> str:
    """YAML text of a cell description (default: :data:`DEFAULTS`)."""
    header = ("# Simulated cell (sim/cell/config.py documents every key). Poses are\n"
              "# [x, y, z, a, b, g] in m and rad, world frame; 'builtin' = shipped headlights.\n")
    return header + yaml.safe_dump(default_config_dict() if d is None else d,
                                   sort_keys=False, default_flow_style=None, width=100)


def _fail(key: str, message: str) -> BadInput:
    return BadInput(f"cell.yaml: {key}: {message}")


def _merge(defaults: dict[str, Any], given: dict[str, Any], key: str) -> dict[str, Any]:
    unknown = sorted(set(given) - set(defaults))
    if unknown:
        raise _fail(key or "top level", f"unknown key(s) {unknown}; expected some of "
                                        f"{sorted(defaults)}")
    out = copy.deepcopy(defaults)
    for k, v in given.items():
        if isinstance(defaults[k], dict):
            if not isinstance(v, dict):
                raise _fail(f"{key}.{k}".strip("."), f"expected a mapping, got {v!r}")
            out[k] = _merge(defaults[k], v, f"{key}.{k}".strip("."))
        else:
            out[k] = v
    return out


def _renamed_keys(given: dict[str, Any]) -> dict[str, Any]:
    """``given`` with the deprecated keys (module docstring) moved to their new places."""
    if "calibration" not in given:
        return given
    old = {} if given["calibration"] is None else given["calibration"]
    if not isinstance(old, dict) or set(old) - {"pose_noise"}:
        raise _fail("calibration", f"expected {{pose_noise: m}} (deprecated; write "
                                   f"variation.calibration.frames instead), got {old!r}")
    out = {k: v for k, v in given.items() if k != "calibration"}
    variation = out.get("variation", {})
    if "pose_noise" not in old or not isinstance(variation, dict):
        return out                      # nothing to move, or _merge names the bad section
    noise = number(old["pose_noise"], "calibration.pose_noise", 0.0)
    calibration = variation.get("calibration", {})
    if not isinstance(calibration, dict):
        return out
    if "frames" in calibration and calibration["frames"] != noise:
        raise _fail("calibration.pose_noise", f"is the old name of variation.calibration.frames;"
                                              f" both given ({noise!r} and "
                                              f"{calibration['frames']!r}): delete calibration:")
    out["variation"] = {**variation, "calibration": {**calibration, "frames": noise}}
    return out


def vector(value: Any, key: str, n: int) -> FloatArray:
    """``value`` as ``n`` finite floats, or a :class:`BadInput` naming ``key``."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise _fail(key, f"expected {n} numbers, got {value!r}") from None
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise _fail(key, f"expected {n} finite numbers, got {value!r}")
    return arr


def number(value: Any, key: str, minimum: float | None = None) -> float:
    """A finite float (>= ``minimum`` when given)."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise _fail(key, f"expected a number, got {value!r}")
    if minimum is not None and value < minimum:
        raise _fail(key, f"expected a number >= {minimum}, got {value!r}")
    return float(value)


def _resolve(value: Any, key: str, base_dir: Path | None, builtin: str) -> Path:
    from importlib import resources

    if not isinstance(value, str) or not value:
        raise _fail(key, f"expected a file name or 'builtin', got {value!r}")
    if value == "builtin":
        return Path(str(resources.files("sim.cell.data").joinpath(builtin)))
    path = Path(value).expanduser()
    if not path.is_absolute() and base_dir is not None:
        path = base_dir / path
    if not path.is_file():
        raise _fail(key, f"file {path} does not exist; give a path relative to cell.yaml or "
                         f"'builtin'")
    return path


def parse_config(d: Any, base_dir: Path | None = None) -> CellConfig:
    """Merge ``d`` over the defaults and check it.

    Parameters
    ----------
    d : mapping or None
        Parsed ``cell.yaml`` (``None``: the defaults).
    base_dir : Path, optional
        Folder relative file names are resolved in.

    Raises
    ------
    BadInput
        One line naming the key, what was expected and what came.
    """
    given = {} if d is None else d
    if not isinstance(given, dict):
        raise _fail("top level", f"expected a mapping, got {type(given).__name__}")
    given = _renamed_keys(given)
    lists = {k: given[k] for k in ("tools", "trolleys", "housings") if k in given}
    scalars = {k: v for k, v in given.items() if k not in lists}
    raw = _merge({k: v for k, v in DEFAULTS.items() if k not in lists}, scalars, "")
    for k in ("tools", "trolleys", "housings"):
        raw[k] = copy.deepcopy(lists.get(k, DEFAULTS[k]))
    ph = raw["physics"]
    physics = PhysicsConfig(number(ph["time_step"], "physics.time_step", 1e-4),
                            int(number(ph["solver_iterations"], "physics.solver_iterations", 1)),
                            bool(ph["kinematic_free_space"]))
    if physics.time_step > 0.02:
        raise _fail("physics.time_step", f"expected at most 0.02 s, got {physics.time_step}")
    vector(raw["robot"]["home"], "robot.home", 7)
    rail = raw["rail"]
    vector(rail["origin"], "rail.origin", 6)
    vector(rail["anchor"], "rail.anchor", 6)
    length = number(rail["length"], "rail.length", 0.05)
    pos = number(rail["position"], "rail.position")
    if not 0.0 <= pos <= length:
        raise _fail("rail.position", f"expected within [0, {length}] m, got {pos}")
    stations = rail.get("stations") or [pos]
    if not isinstance(stations, list) or not stations:
        raise _fail("rail.stations", f"expected a list of positions [m], got {stations!r}")
    for i, x in enumerate(stations):
        if not 0.0 <= number(x, f"rail.stations[{i}]") <= length:
            raise _fail(f"rail.stations[{i}]", f"expected within [0, {length}] m, got {x}")
    for k in ("carriage_mass", "friction", "brake_force"):
        number(rail[k], f"rail.{k}", 0.0)
    table = raw["table"]
    vector(table["centre"], "table.centre", 3)
    vector(table["handle"], "table.handle", 6)
    indices = table["indices"]
    if not isinstance(indices, list) or not indices:
        raise _fail("table.indices", f"expected a list of angles (rad), got {indices!r}")
    for i, a in enumerate(indices):
        number(a, f"table.indices[{i}]")
    idx = table["index"]
    if isinstance(idx, bool) or not isinstance(idx, int) or not 0 <= idx < len(indices):
        raise _fail("table.index", f"expected an integer in [0, {len(indices) - 1}], got {idx!r}")
    hexa = raw["hexapods"]
    vector(hexa["origin"], "hexapods.origin", 6)
    vector(hexa["coupling"], "hexapods.coupling", 6)
    problem_path = _resolve(hexa["problem"], "hexapods.problem", base_dir,
                            "headlights_problem.yaml")
    solution_path = _resolve(hexa["solution"], "hexapods.solution", base_dir,
                             "headlights_solution.json")
    tools = []
    if not isinstance(raw["tools"], list):
        raise _fail("tools", f"expected a list, got {raw['tools']!r}")
    for i, t in enumerate(raw["tools"]):
        if not isinstance(t, dict) or t.get("kind") not in ("gripper", "screwdriver") \
                or not isinstance(t.get("name"), str):
            raise _fail(f"tools[{i}]", "expected {name, kind: gripper|screwdriver, slot}")
        tools.append(ToolConfig(t["name"], t["kind"], vector(t.get("slot"), f"tools[{i}].slot", 6),
                                str(t.get("fingertips", ""))))
    kinds = sorted(t.kind for t in tools)
    if kinds != ["gripper", "screwdriver"]:
        raise _fail("tools", f"expected exactly one gripper and one screwdriver, got {kinds}")
    trolleys = []
    for i, tr in enumerate(raw["trolleys"]):
        if not isinstance(tr, dict) or not isinstance(tr.get("name"), str):
            raise _fail(f"trolleys[{i}]", "expected {name, pose, parts}")
        parts = tuple(PartConfig(str(pt["name"]),
                                 vector(pt.get("grasp"), f"trolleys[{i}].parts[{j}].grasp", 6),
                                 number(pt.get("width", 0.03), f"trolleys[{i}].parts[{j}].width",
                                        0.0))
                      for j, pt in enumerate(tr.get("parts") or []))
        trolleys.append(TrolleyConfig(tr["name"], vector(tr.get("pose"), f"trolleys[{i}].pose",
                                                         6), parts))
    places = {"hexapods"} | {t.name for t in trolleys}
    housings = raw["housings"]
    if not isinstance(housings, dict):
        raise _fail("housings", f"expected a mapping name -> place, got {housings!r}")
    for name, place in housings.items():
        if place not in places:
            raise _fail(f"housings.{name}", f"expected one of {sorted(places)}, got {place!r}")
    fs = raw["fingertip_station"]
    vector(fs["pose"], "fingertip_station.pose", 6)
    number(raw["screwdriver"]["stiffness"], "screwdriver.stiffness", 1e-6)
    parse_variation(raw["variation"])
    lt = raw["latch"]
    for k in ("position_tolerance", "angle_tolerance", "max_force"):
        number(lt[k], f"latch.{k}", 1e-9)
    name = raw["name"]
    if not isinstance(name, str) or not name:
        raise _fail("name", f"expected a non-empty string, got {name!r}")
    return CellConfig(name, physics, raw, base_dir, tuple(tools), tuple(trolleys), problem_path,
                      solution_path)


class _CellYamlLoader(yaml.SafeLoader):
    """The safe loader, reading numbers in exponent form (``3e-5``, ``1.5e3``) as numbers, as
    YAML 1.2 and JSON do (YAML 1.1 wants a dot and a signed exponent and reads them as text;
    an operator writing ``position: 3e-5`` got "expected a number")."""


_CellYamlLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(f"^(?:{EXPONENT_NUMBER.pattern})$"),   # the layout files' rule
    list("-+.0123456789"))


def variation_config(cfg: CellConfig) -> VariationConfig:
    """The cell's ``variation:`` section, parsed (checked already by :func:`parse_config`)."""
    return parse_variation(cfg.section("variation"))


def load_config(path: str | Path) -> CellConfig:
    """Read and parse ``cell.yaml``.

    Raises
    ------
    BadInput
        When the file is missing, is not YAML or does not match the schema.
    """
    file = Path(path)
    try:
        text = file.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise BadInput(f"no cell description at {file}; run 'cell init' to write the default"
                       ) from None
    try:
        data = yaml.load(text, Loader=_CellYamlLoader)  # noqa: S506 - a SafeLoader
    except yaml.YAMLError as exc:
        raise BadInput(f"{file}: not valid YAML ({exc})") from None
    return parse_config(data, file.parent)


def with_solution(cfg: CellConfig, solution: dict[str, Any], folder: str | Path) -> CellConfig:
    """``cfg`` with the hexapods placed from ``solution`` instead of ``hexapods.solution``.

    The cell reads its layout from a file, so the solution is written to
    ``folder/layout-<sha256 of its JSON, 16 hex>.json`` (the same solution is the same file;
    ``folder`` is created) and ``hexapods.solution`` of the returned config names that file.
    ``cfg`` itself, and the ``cell.yaml`` it came from, are unchanged.

    Parameters
    ----------
    cfg : CellConfig
    solution : dict
        A layout solution mapping (:meth:`sim.layout.solution.LayoutSolution.to_dict`), for
        the hexapods of ``cfg``'s layout problem (``hexapods.problem``).
    folder : str or Path
        Where the solution file goes (e.g. the workspace's state folder).

    Raises
    ------
    BadInput
        The mapping is not a layout solution, names other hexapods than the problem, or lacks
        the current workpiece (``hexapods.workpiece``).
    """
    from sim.layout.errors import LayoutError
    from sim.layout.problem import load_problem
    from sim.layout.solution import LayoutSolution

    try:
        parsed = LayoutSolution.from_dict(solution)
    except LayoutError as exc:
        raise _fail("hexapods.solution", f"expected a layout solution, got one with {exc}"
                    ) from None
    try:
        problem = load_problem(cfg.problem_path)
    except LayoutError as exc:
        raise _fail("hexapods.problem", str(exc)) from None
    names = [h.name for h in problem.hexapods]
    if parsed.hexapod_names != names:
        raise _fail("hexapods.solution", f"the layout places hexapods {parsed.hexapod_names} "
                                         f"but the problem {cfg.problem_path.name} has {names}; "
                                         "accept a layout of this cell's problem")
    workpiece = cfg.section("hexapods")["workpiece"]
    if workpiece not in parsed.workpiece_names:
        raise _fail("hexapods.workpiece", f"expected one of the layout's workpieces "
                                          f"{parsed.workpiece_names}, got {workpiece!r}")
    text = parsed.to_json() + "\n"
    path = Path(folder) / f"layout-{hashlib.sha256(text.encode()).hexdigest()[:16]}.json"
    if not path.is_file():
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
    raw = cfg.to_dict()
    raw["hexapods"]["solution"] = str(path.absolute())
    return dataclasses.replace(cfg, raw=raw, solution_path=path.absolute())
