"""Wiring of background jobs: the job-kind registry ``cell worker`` runs.

The engine's worker knows no job kinds; the runners are the engine's
(:mod:`engine.operations.layout_jobs`: progress records, cancellation, the task pool) and the
solvers the simulation's (:mod:`sim.layout.jobs`, :mod:`sim.search.placement`).
"""

from __future__ import annotations

from functools import partial

from engine.jobs import JobKind
from engine.operations.layout_jobs import (
    LAYOUT,
    LAYOUT_BATCH,
    LAYOUT_MULTISTART,
    LAYOUT_SEARCH,
    PoolJob,
    run_layout,
)
from engine.parallel import warm
from sim.layout import jobs as layout
from sim.search import placement

from .search import evaluate_placement, preload

__all__ = ["registry"]


def registry() -> dict[str, JobKind]:
    """Every job kind the console's worker runs, by name."""
    kinds = [
        JobKind(LAYOUT, partial(run_layout, optimise=layout.optimise_job),
                layout.summarise_layout, "fixture layout optimisation (thesis 3.1)"),
        JobKind(LAYOUT_MULTISTART,
                PoolJob(partial(layout.multistart_job, cache=warm), "start", layout.task_line),
                layout.summarise_multistart, "layout best of K starts on the task pool"),
        JobKind(LAYOUT_BATCH, PoolJob(layout.batch_job, "problem", layout.task_line),
                layout.summarise_batch, "a batch of layout problems on the task pool"),
        JobKind(LAYOUT_SEARCH,
                PoolJob(partial(placement.search_job, evaluate=evaluate_placement), "placement",
                        placement.placement_line, initializer=preload),
                placement.summarise_search, "layout search in simulation (thesis 3.2.2)"),
    ]
    return {kind.name: kind for kind in kinds}
