"""The simulated cell behind the device ports of :mod:`engine.ports` (thesis 2.1.2-2.1.4, 3.2).

``make_sim_cell(config=None, seed=0) -> SimCell``: PyBullet DIRECT, one client per cell, the
project's Panda on a passive rail, a passive rotary table, passive hexapods placed from a layout
solution, tools, trolleys and the headlight housings. :mod:`sim.cell.core` holds the world,
the arm, time, events and faults; :mod:`sim.cell.parts` has one model per part (rail, table,
hexapods, the tool changer's latch, the tool rack, trolleys) in a registry by name;
:mod:`sim.cell.stepper` advances time (kinematic fast path / full dynamics while a passive
part is free); :mod:`sim.cell.devices` are the ports, thin views over those models.
"""

from __future__ import annotations

from .cell import SimCell, make_sim_cell
from .config import CellConfig, default_config_dict, load_config, parse_config

__all__ = ["CellConfig", "SimCell", "default_config_dict", "load_config", "make_sim_cell",
           "parse_config"]
