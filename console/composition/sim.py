"""``cell init`` and ``cell sim``: the workspace's simulated cell and the simulation's figures,
for the reconfiguration operations of :mod:`engine.operations.reconfigure`.

The mechanical state of the simulated cell persists in the workspace between commands
(:mod:`sim.cell.persistence`); the commands save it after every command, also after a failed
one (the cell is then in its safe state).
"""

from __future__ import annotations

from typing import Any

from engine.operations import reconfigure
from engine.store import SkillStore
from engine.workspace import open_workspace
from sim.cell.persistence import CellFiles
from sim.cell.plots import plot_leg_lengths, plot_torques

from .cells import open_cell, save_cell

__all__ = ["LEG_PLOT", "TORQUE_PLOT", "init_workspace", "open_cell", "save_cell"]

#: Joint torques during a rail push (thesis Fig. 2.5d).
TORQUE_PLOT: reconfigure.Plotter = plot_torques
#: Leg lengths along the hexapod carries (Fig. 3.4b/d).
LEG_PLOT: reconfigure.Plotter = plot_leg_lengths


def init_workspace(home: str | None, force: bool = False) -> dict[str, Any]:
    """``cell init``: the default ``cell.yaml`` (kept when it exists, unless ``force``), the
    saved state reset, the examples installed (:func:`engine.operations.reconfigure.set_up`).

    Returns the keys of :func:`~engine.operations.reconfigure.set_up` after ``home``,
    ``cell_yaml``, ``written`` and ``state``.
    """
    ws = open_workspace(home)
    files = CellFiles(ws.root)
    written = files.install_default(force=force)
    done = reconfigure.set_up(ws, SkillStore(ws.store_dir), lambda: open_cell(ws),
                              save=files.save_state, overwrite=force)
    return {"home": str(ws.root), "cell_yaml": str(files.config), "written": written,
            "state": str(files.state), **done}
