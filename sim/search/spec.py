"""The search file of a layout search in simulation (thesis 3.2.2) and placed cell configs.

A search file (YAML) names the sequence, the component to move and the placements::

    search: rail-base                  # a label
    sequence: reposition_rail          # example behaviour name, or a behaviour .yaml path
    parameters: {}                     # behaviour parameters (optional)
    component: robot_base              # robot_base | tool_rack | hexapods | trolley:<name>
    cell: null                         # cell.yaml (optional; default: the default cell)
    grid:                              # offsets (m, world x/y) from the current placement
      x: {from: -0.1, to: 0.1, step: 0.1}
      y: [0.0]                         # a range mapping or a list; omitted: [0.0]
    # placements: [[0.0, 0.0], [0.05, 0.0]]   # instead of grid: an explicit list
    seed: 0
    teach: once                        # once (default) | placement

``teach``: the example skills are taught by :func:`engine.behaviours.examples.install_examples`
either ``once`` per worker on the current layout (default: the robot program stays as taught
while the component moves, as when a taught cell is rearranged) or on every ``placement``'s
own cell (the program follows the component; a placement where some example skill cannot be
taught fails with that reason). States that read a component's pose when they run follow it
either way: ``pick_tool``/``place_tool`` approach the rack slot where it is, ``move_rail`` the
rail anchor; taught poses (``cartesian_pose`` skills, recorded transfers) stay where they were
taught with ``once``. So a search that moves the tool rack under ``screw_side`` (the example,
``cell layout example search``) needs no re-teaching, while moving a component that taught
poses refer to (the housing on the hexapods, say) needs ``teach: placement`` for the program
to follow it.

What an offset ``(dx, dy)`` moves (every pose field of that component, world frame):

* ``robot_base``: ``dx`` shifts the carriage's start position along the rail
  (``rail.position``; the rail's x axis is the world's); ``dy`` shifts the whole rail
  (``rail.origin`` and its ``anchor``) sideways.
* ``tool_rack``: every tool slot (``tools[*].slot``).
* ``hexapods``: the hexapod system (``hexapods.origin``).
* ``trolley:<name>``: the trolley (``pose``) and its parts' grasp poses.

The offset ``(0, 0)`` -- the current layout -- is always evaluated (added when the grid lacks
it), so the result can say how much the best placement improves on it.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from engine.errors import BadInput, excerpt

__all__ = ["COMPONENTS", "EXAMPLE_SEARCH", "TEACH", "SearchSpec", "load_search", "placed_config",
           "search_from_dict"]

#: The example search file (``cell layout example search``): the tool rack over a 3 x 3 grid
#: while the robot fastens a screw with the screwdriver it takes from the rack
#: (``screw_side``); pick and place follow the slots where they are, so cycle time and the
#: torque sum change with the rack's placement in both x and y, and the placement the arm
#: cannot serve fails with its reason (Fig. 3.5).
EXAMPLE_SEARCH = """\
# Layout search in simulation (thesis 3.2.2, Fig. 3.5): move the tool rack over a 3 x 3 grid,
# fasten one screw on the round part at every placement (take the screwdriver from the rack,
# screw, put it back) and compare cycle time and the total sum of torques (3.24). The rack's
# slots are read from the cell at run time, so the robot program follows the rack; placements
# the arm cannot serve fail with the reason (e.g. the path leaves the arm's reach).
search: tool-rack
sequence: screw_side
parameters: {index: 0}
component: tool_rack             # robot_base | tool_rack | hexapods | trolley:<name>
grid:
  x: {from: -0.3, to: 0.3, step: 0.3}    # rack offset along world x (m), toward the robot: +
  y: {from: -0.1, to: 0.1, step: 0.1}    # rack offset along world y (m)
seed: 0
teach: once                      # the taught skills (home, screw pose) do not depend on the rack
"""

#: Components a search can move (``trolley:<name>`` for a part trolley).
COMPONENTS = ("robot_base", "tool_rack", "hexapods", "trolley:<name>")
_KEYS = {"search", "sequence", "parameters", "component", "cell", "grid", "placements", "seed",
         "description", "teach"}
#: When the example skills are taught: ``once`` per worker on the current layout (the program
#: stays as taught while the component moves), or anew on every ``placement``'s cell.
TEACH = ("once", "placement")


def _fail(message: str) -> BadInput:
    return BadInput(f"search file: {message}")


def _axis(value: Any, key: str) -> list[float]:
    if value is None:
        return [0.0]
    if isinstance(value, list | tuple):
        if not value:
            raise _fail(f"grid.{key}: expected a non-empty list of offsets (m), got []")
        return [float(v) for v in value]
    if isinstance(value, dict):
        try:
            lo, hi, step = float(value["from"]), float(value["to"]), float(value["step"])
        except (KeyError, TypeError, ValueError):
            raise _fail(f"grid.{key}: expected {{from: m, to: m, step: m}}, got {excerpt(value)}"
                        ) from None
        if step <= 0 or hi < lo:
            raise _fail(f"grid.{key}: expected from <= to and step > 0, got {excerpt(value)}")
        n = int(np.floor((hi - lo) / step + 1e-9)) + 1
        return [round(lo + i * step, 12) for i in range(n)]
    raise _fail(f"grid.{key}: expected a list or {{from, to, step}}, got {excerpt(value)}")


@dataclass(frozen=True)
class SearchSpec:
    """A parsed search file (see the module docstring).

    Attributes
    ----------
    name, sequence, component : str
    parameters : dict
        Behaviour parameters.
    cell : dict or None
        The cell config mapping (None: the default cell).
    xs, ys : tuple of float
        Grid axes (m); empty when ``placements`` was given as a list.
    offsets : tuple of (float, float)
        Every placement's offset (m), (0, 0) included; row-major over (y, x) for a grid.
    seed : int
    teach : {"once", "placement"}
    """

    name: str
    sequence: str
    component: str
    parameters: dict[str, Any] = field(default_factory=dict)
    cell: dict[str, Any] | None = None
    xs: tuple[float, ...] = ()
    ys: tuple[float, ...] = ()
    offsets: tuple[tuple[float, float], ...] = ((0.0, 0.0),)
    seed: int = 0
    teach: str = "once"

    def to_dict(self) -> dict[str, Any]:
        where: dict[str, Any] = ({"grid": {"x": list(self.xs), "y": list(self.ys)}} if self.xs
                                 else {"placements": [list(o) for o in self.offsets]})
        return {"search": self.name, "sequence": self.sequence, "component": self.component,
                "parameters": dict(self.parameters), "cell": self.cell, "seed": self.seed,
                "teach": self.teach, **where}


def search_from_dict(d: Any, base_dir: Path | None = None) -> SearchSpec:
    """Parse a search mapping; relative ``cell``/``sequence`` paths resolve from ``base_dir``."""
    if not isinstance(d, dict):
        raise _fail(f"expected a mapping, got {type(d).__name__}")
    unknown = set(d) - _KEYS
    if unknown:
        raise _fail(f"unknown keys {sorted(unknown)}; expected some of {sorted(_KEYS)}")
    for key in ("sequence", "component"):
        if not isinstance(d.get(key), str) or not d[key]:
            raise _fail(f"expected `{key}:` (a string), got {excerpt(d.get(key))}")
    component = d["component"]
    if component not in COMPONENTS[:3] and not (component.startswith("trolley:")
                                                and len(component) > 8):
        raise _fail(f"component: expected one of {list(COMPONENTS)}, got {excerpt(component)}")
    sequence = d["sequence"]
    if sequence.endswith((".yaml", ".yml")) and base_dir is not None:
        sequence = str((base_dir / sequence).resolve())
    cell = d.get("cell")
    if isinstance(cell, str):
        path = Path(cell) if base_dir is None else base_dir / cell
        try:
            cell = yaml.safe_load(path.read_text(encoding="utf-8"))
        except (OSError, yaml.YAMLError) as exc:
            raise _fail(f"cell: cannot read {path}: {exc}") from None
    if cell is not None and not isinstance(cell, dict):
        raise _fail(f"cell: expected a cell.yaml path or mapping, got {excerpt(cell)}")
    xs: list[float] = []
    ys: list[float] = []
    if d.get("placements") is not None:
        if d.get("grid") is not None:
            raise _fail("give either `grid:` or `placements:`, not both")
        try:
            offsets = [(float(p[0]), float(p[1])) for p in d["placements"]]
        except (TypeError, ValueError, IndexError):
            raise _fail(f"placements: expected a list of [dx, dy] (m), got "
                        f"{excerpt(d['placements'])}") from None
    else:
        grid = d.get("grid") or {}
        if not isinstance(grid, dict):
            raise _fail(f"grid: expected a mapping with x and y, got {excerpt(grid)}")
        xs, ys = _axis(grid.get("x"), "x"), _axis(grid.get("y"), "y")
        offsets = [(x, y) for y in ys for x in xs]
    if not any(abs(x) < 1e-12 and abs(y) < 1e-12 for x, y in offsets):
        offsets.append((0.0, 0.0))
    teach = d.get("teach") or "once"
    if teach not in TEACH:
        raise _fail(f"teach: expected one of {list(TEACH)}, got {excerpt(teach)}")
    params = d.get("parameters") or {}
    if not isinstance(params, dict):
        raise _fail(f"parameters: expected a mapping, got {excerpt(params)}")
    return SearchSpec(name=str(d.get("search") or sequence), sequence=sequence,
                      component=component, parameters=params, cell=cell, xs=tuple(xs),
                      ys=tuple(ys), offsets=tuple(offsets), seed=int(d.get("seed") or 0),
                      teach=teach)


def load_search(path: str | Path) -> SearchSpec:
    """Read and parse a search file (raises BadInput with the reason)."""
    p = Path(path)
    try:
        data = yaml.safe_load(p.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as exc:
        raise _fail(f"cannot read {p}: {exc}") from None
    return search_from_dict(data, p.parent.absolute())


def _shift(pose: list[float], dx: float, dy: float) -> list[float]:
    out = [float(v) for v in pose]
    out[0] += dx
    out[1] += dy
    return out


def placed_config(base: dict[str, Any], component: str, offset: tuple[float, float]
                  ) -> dict[str, Any]:
    """A copy of the merged cell config ``base`` with ``component`` moved by ``offset`` (m)."""
    cfg = copy.deepcopy(base)
    dx, dy = float(offset[0]), float(offset[1])
    if component == "robot_base":
        rail = cfg["rail"]
        rail["position"] = float(rail["position"]) + dx
        rail["origin"] = _shift(rail["origin"], 0.0, dy)
        rail["anchor"] = _shift(rail["anchor"], 0.0, dy)
    elif component == "tool_rack":
        for tool in cfg["tools"]:
            tool["slot"] = _shift(tool["slot"], dx, dy)
    elif component == "hexapods":
        cfg["hexapods"]["origin"] = _shift(cfg["hexapods"]["origin"], dx, dy)
    else:
        name = component.split(":", 1)[1]
        trolleys = [t for t in cfg["trolleys"] if t["name"] == name]
        if not trolleys:
            raise _fail(f"component {excerpt(component)}: no trolley {excerpt(name)} in the "
                        f"cell; trolleys: {[t['name'] for t in cfg['trolleys']]}")
        trolley = trolleys[0]
        trolley["pose"] = _shift(trolley["pose"], dx, dy)
        for part in trolley.get("parts", []):
            part["grasp"] = _shift(part["grasp"], dx, dy)
    return cfg
