"""Wiring of the layout search in simulation (thesis 3.2.2): ``cell layout search`` and the
``layout_search`` job.

One placement is one pool task, :func:`evaluate_placement`: the simulation's placement
(:func:`sim.search.placement.evaluate_placement`: placed cell, torque sum) with the engine's
headless run (:func:`engine.operations.search.evaluate`) and the worker-process cache
(:func:`engine.parallel.warm`). :data:`EXAMPLE_SEARCH` is ``cell layout example search``.
"""

from __future__ import annotations

from functools import partial
from typing import Any

from engine.operations import search as headless
from engine.parallel import OnResult, TaskPool, make_pool, warm
from sim.search import (
    EXAMPLE_SEARCH,
    SearchSpec,
    failure_legend,
    heat_map_png,
    heat_map_text,
    load_search,
    placement,
)
from sim.search.placement import search_params

__all__ = ["EXAMPLE_SEARCH", "SearchSpec", "evaluate_placement", "failure_legend",
           "heat_map_png", "heat_map_text", "load_search", "preload", "run_search",
           "search_params", "search_pool"]


def evaluate_placement(item: dict[str, Any]) -> dict[str, Any]:
    """Pool task: one placement (``item``: ``spec``, ``offset``, ``index``)."""
    return placement.evaluate_placement(item, run=headless.evaluate, cache=warm)


def preload() -> None:
    """Pool initializer: the simulation imported and the robot model built in the worker."""
    placement.preload(warm)


def search_pool(cluster: str | None, workers: int | None) -> TaskPool:
    """The task pool of a search (warm workers: :func:`preload`)."""
    return make_pool(cluster, workers, initializer=preload)


def run_search(spec: SearchSpec, pool: TaskPool,
               on_result: OnResult | None = None) -> dict[str, Any]:
    """Every placement of ``spec`` on ``pool`` (:func:`sim.search.placement.search`)."""
    doc = placement.search(spec, evaluate=evaluate_placement,
                           map_fn=partial(pool.map, on_result=on_result))
    return {**doc, "pool": pool.name, "workers": pool.n_workers}
