"""The simulated cell behind the device ports of :mod:`engine.ports` (thesis 2.1.2-2.1.4, 3.2).

``make_sim_cell(config=None, seed=0) -> SimCell``: PyBullet DIRECT, one client per cell, the
project's Panda on a passive rail, a passive rotary table, passive hexapods placed from a layout
solution, tools, trolleys and the headlight housings. :mod:`sim.cell.core` holds the world,
the arm, time, events and faults; :mod:`sim.cell.parts` has one model per part (rail, table,
hexapods, the tool changer's latch, the tool rack, trolleys) in a registry by name;
:mod:`sim.cell.stepper` advances time (kinematic fast path / full dynamics while a passive
part is free); :mod:`sim.cell.devices` are the ports, thin views over those models;
:mod:`sim.cell.variation` the run's tolerances and noise (``SimCell.reseed(seed)``) and the
measuring station (``SimCell.measure_seated``) that reads the assembly they produce.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .cell import SimCell, make_sim_cell
    from .config import CellConfig, default_config_dict, load_config, parse_config

_FROM_CELL = ("SimCell", "make_sim_cell")
_FROM_CONFIG = ("CellConfig", "default_config_dict", "load_config", "parse_config")


def __getattr__(name: str) -> object:
    """Import the public name from its module on first use: reading this package's data
    (``importlib.resources.files("sim.cell")``) or its config does not build the world."""
    if name in _FROM_CELL:
        from . import cell

        return getattr(cell, name)
    if name in _FROM_CONFIG:
        from . import config

        return getattr(config, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})


__all__ = ["CellConfig", "SimCell", "default_config_dict", "load_config", "make_sim_cell",
           "parse_config"]
