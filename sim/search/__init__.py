"""Layout search in simulation (thesis 3.2.2): search files, placed configs, metrics, reports.

:mod:`sim.search.placement` evaluates one placement (the headless run comes from the engine)
and a whole search over a task map.
"""

from __future__ import annotations

from .metrics import torque_sum, uniform_joint_trajectory
from .report import (
    FAILURE_KINDS,
    failure_kind,
    failure_legend,
    heat_map_png,
    heat_map_text,
    summarise,
)
from .spec import (
    COMPONENTS,
    EXAMPLE_SEARCH,
    SearchSpec,
    load_search,
    placed_config,
    search_from_dict,
)

__all__ = ["COMPONENTS", "EXAMPLE_SEARCH", "FAILURE_KINDS", "SearchSpec", "failure_kind",
           "failure_legend", "heat_map_png", "heat_map_text", "load_search",
           "placed_config", "search_from_dict", "summarise", "torque_sum",
           "uniform_joint_trajectory"]
