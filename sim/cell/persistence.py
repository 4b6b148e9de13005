"""Where a workspace keeps its simulated cell between processes.

Each ``cell sim ...`` command is a fresh process, so the cell lives in files of the workspace:

* ``cell.yaml`` -- the cell's description (:mod:`sim.cell.config`), written by ``cell init``;
* ``sim_state.json`` -- its mechanical state (:meth:`SimCell.sim_state`: rail, table, plates,
  arm, tool changer, tools, workpiece), read when the cell is built and rewritten atomically
  by whoever owns the cell (after every command, periodically by the cell server);
* ``frames.json`` -- the calibrated component frames (:class:`~sim.cell.devices.frames.
  SimFrames` writes it itself);
* ``layouts/layout-<hash>.json`` -- the operator's accepted layout (kept in the store,
  :mod:`engine.operations.layouts`) as the file the cell reads it from.

The saved state records which layout file placed the hexapods (``"layout"``). When the cell is
next built with another layout (one was accepted since), the plates of the saved state belong
to bases that moved: the hexapods are then built at the new layout's pose of the saved
workpiece and the rest of the state (rail, table, arm, latch, tools) is restored.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from engine.capabilities import Persistable
from engine.errors import BadInput

from .cell import SimCell, make_sim_cell
from .config import CellConfig, config_yaml, load_config, with_solution
from .devices.frames import write_json_atomic

CELL_FILE = "cell.yaml"
STATE_FILE = "sim_state.json"
FRAMES_FILE = "frames.json"
LAYOUTS_FOLDER = "layouts"


@dataclass(frozen=True)
class CellFiles:
    """The simulated cell's files in the workspace folder ``root``."""

    root: Path

    @property
    def config(self) -> Path:
        """``cell.yaml``."""
        return self.root / CELL_FILE

    @property
    def state(self) -> Path:
        """``sim_state.json``."""
        return self.root / STATE_FILE

    @property
    def frames(self) -> Path:
        """``frames.json``."""
        return self.root / FRAMES_FILE

    def installed(self) -> bool:
        """Whether the workspace has a simulated cell (``cell.yaml``)."""
        return self.config.is_file()

    def install_default(self, *, force: bool = False) -> bool:
        """Write the default ``cell.yaml`` (an existing one is kept unless ``force``) and
        forget the saved state; returns whether ``cell.yaml`` was written."""
        wrote = False
        if force or not self.config.exists():
            tmp = self.config.with_suffix(".yaml.tmp")
            tmp.write_text(config_yaml(), encoding="utf-8")
            tmp.replace(self.config)
            wrote = True
        self.state.unlink(missing_ok=True)
        return wrote

    def load_config(self, layout: dict[str, Any] | None = None) -> CellConfig:
        """The parsed ``cell.yaml``; BadInput naming ``cell init`` when there is none.

        ``layout`` (a layout solution mapping, the operator's accepted layout) places the
        hexapods instead of ``cell.yaml``'s ``hexapods.solution``
        (:func:`sim.cell.config.with_solution`; BadInput when it does not fit the cell).
        """
        if not self.config.exists():
            raise BadInput(f"no {CELL_FILE} in {self.root}; run 'cell init --home {self.root}' "
                           "first")
        cfg = load_config(self.config)
        if layout is not None:
            cfg = with_solution(cfg, layout, self.root / LAYOUTS_FOLDER)
        return cfg

    def load_state(self) -> dict[str, Any] | None:
        """The saved state (None when there is none; BadInput when it is not JSON)."""
        if not self.state.exists():
            return None
        try:
            state: dict[str, Any] = json.loads(self.state.read_text(encoding="utf-8"))
        except ValueError as exc:
            raise BadInput(f"{self.state}: not JSON ({exc}); delete it to start from "
                           f"{CELL_FILE}") from None
        return state

    def save_state(self, cell: Persistable) -> Path:
        """Write the cell's state atomically, with the layout file that placed its hexapods."""
        state = cell.sim_state()
        if isinstance(cell, SimCell):
            state["layout"] = cell.config.solution_path.name
        write_json_atomic(self.state, state)
        return self.state

    def build_cell(self, config: CellConfig | None = None, seed: int = 0) -> SimCell:
        """The cell of ``config`` (default: :meth:`load_config`) in its saved state, its
        calibrated frames persisting to ``frames.json``."""
        cfg = self.load_config() if config is None else config
        state = self.load_state()
        if state is not None and state.get("layout", cfg.solution_path.name) \
                != cfg.solution_path.name:
            cfg, state = _on_new_layout(cfg, state)
        return make_sim_cell(cfg, seed=seed, state=state, frames_path=self.frames)


def _on_new_layout(cfg: CellConfig, state: dict[str, Any]
                   ) -> tuple[CellConfig, dict[str, Any]]:
    """The config and state of a cell whose layout changed since its state was saved: the
    hexapods at the new layout's pose of the saved workpiece (module docstring)."""
    from sim.layout.solution import load_solution

    raw = cfg.to_dict()
    workpiece = state.get("workpiece")
    if workpiece in load_solution(cfg.solution_path).workpiece_names:
        raw["hexapods"]["workpiece"] = workpiece
    else:
        workpiece = raw["hexapods"]["workpiece"]
    return dataclasses.replace(cfg, raw=raw), {**state, "hexapods": {}, "workpiece": workpiece}
