"""Running layout jobs in ``cell worker``: progress records and cancellation around a solver.

The solvers are the simulation's (fixture layout optimisation, thesis 3.1; layout search,
3.2.2) and come in as plain callables; this module turns what they report into the job's
progress (:meth:`engine.jobs.JobContext.report`) and the operator's cancel into a stop:

* :func:`run_layout` -- kind ``"layout"``: one optimisation, one progress record per IPOPT
  iteration (objective, largest scaled constraint violation in m or rad, the iteration
  counted over all starts and collision rounds; throttled by the job context) plus the
  solver's one-line messages; ``fraction`` is the share of the K starts begun. A cancel stops
  IPOPT at its next iteration (``User_Requested_Stop``) and the job right after.
* :class:`PoolJob` -- kinds ``"layout_multistart"``, ``"layout_batch"``, ``"layout_search"``:
  the solver maps its tasks over a task pool (:func:`engine.parallel.make_pool` with the job's
  ``cluster`` and ``workers``); one progress record per finished task
  (``"start 3/8: Solve_Succeeded"``), ``fraction`` the share of tasks done. A cancel drops
  the tasks not yet finished and ends the job as cancelled.

The console's composition root builds the worker's registry ``{name: JobKind(...)}`` from
these runners and the simulation's solvers.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from engine.errors import EngineError
from engine.jobs import JobContext
from engine.parallel import Result, make_pool

__all__ = ["LAYOUT", "LAYOUT_BATCH", "LAYOUT_MULTISTART", "LAYOUT_SEARCH", "IterationProgress",
           "Optimiser", "PoolJob", "PoolSolver", "run_layout"]

#: Kind of a single layout optimisation (``cell layout submit``, the Jobs screen).
LAYOUT = "layout"
#: Kind of a parallel best-of-K layout (``cell layout multistart --submit``).
LAYOUT_MULTISTART = "layout_multistart"
#: Kind of a batch of layout problems (``cell layout batch --submit``).
LAYOUT_BATCH = "layout_batch"
#: Kind of a layout search in simulation (``cell layout search --submit``).
LAYOUT_SEARCH = "layout_search"

log = logging.getLogger("engine.operations.layout_jobs")

#: ``map_fn(fn, items)``: one :class:`~engine.parallel.Result` per item, in item order.
TaskMap = Callable[[Callable[[Any], Any], Sequence[Any]], list[Result]]


class Optimiser(Protocol):
    """The solver of a ``"layout"`` job (:func:`sim.layout.jobs.optimise_job`)."""

    def __call__(self, params: dict[str, Any], *, progress: Callable[[str], None],
                 on_iteration: Callable[[int, float, float], bool]) -> dict[str, Any]:
        """Solve the problem in ``params``; ``on_iteration(iteration, objective, violation)``
        after every IPOPT iteration (iteration 0 begins a solve) returns True to stop."""
        ...


class PoolSolver(Protocol):
    """The solver of a pool job (e.g. :func:`sim.layout.jobs.multistart_job`)."""

    def __call__(self, params: dict[str, Any], map_fn: TaskMap,
                 progress: Callable[[str], None]) -> dict[str, Any]:
        """Solve the job in ``params``, running its tasks with ``map_fn``."""
        ...


class IterationProgress:
    """IPOPT iteration hook writing a job's progress (see the module docstring).

    Parameters
    ----------
    ctx : JobContext
    n_solves : int
        Solves expected (the K starts): ``fraction`` = (solves begun - 1) / K, below 1.
    """

    def __init__(self, ctx: JobContext, n_solves: int) -> None:
        self.ctx = ctx
        self.n_solves = max(int(n_solves), 1)
        self.iterations = 0
        self.solves = 0

    def __call__(self, iteration: int, objective: float, violation: float) -> bool:
        if iteration == 0:
            self.solves += 1
        self.iterations += 1
        try:
            self.ctx.report(iteration=self.iterations, objective=objective, violation=violation,
                            fraction=min((self.solves - 1) / self.n_solves, 0.99), check=False)
        except EngineError as exc:  # store busy: skip this record, never raise into IPOPT
            log.warning("progress not written: %s", exc)
        return self.ctx.should_stop()


def run_layout(ctx: JobContext, *, optimise: Optimiser) -> dict[str, Any]:
    """Runner of ``"layout"`` jobs: ``optimise(ctx.params, ...)`` with progress and cancel.

    ``ctx.params["starts"]`` (K) sizes the progress fraction. Returns what ``optimise``
    returns (a layout solution mapping); raises :class:`~engine.jobs.JobCancelled` when the
    operator cancelled.
    """
    hook = IterationProgress(ctx, int(ctx.params.get("starts") or 1))
    ctx.report(fraction=0.0)
    result = optimise(ctx.params, progress=lambda message: ctx.report(message=message),
                      on_iteration=hook)
    ctx.check()
    ctx.report(message=f"done: {result['status']}, objective {result['objective']:.6g}",
               fraction=1.0)
    return result


@dataclass(frozen=True)
class PoolJob:
    """Runner of a job whose work is a map over a task pool (see the module docstring).

    Attributes
    ----------
    solve : PoolSolver
        ``solve(params, map_fn, progress) -> result``.
    what : str
        What one task is, for the progress lines (``"start"``, ``"problem"``, ``"placement"``).
    line : callable
        ``line(value) -> (objective or None, status text)`` of a finished task's value.
    initializer : callable, optional
        Run once in every new worker process of the pool (module-level; pre-loads warm state).
    """

    solve: PoolSolver
    what: str
    line: Callable[[Any], tuple[float | None, str]]
    initializer: Callable[[], None] | None = None

    def __call__(self, ctx: JobContext) -> dict[str, Any]:
        """Run the job of ``ctx`` (``cluster``/``workers`` of its params choose the pool);
        the result is the solver's plus ``pool`` (its name) and ``workers``."""
        params = ctx.params
        cancel = threading.Event()
        pool = make_pool(params.get("cluster"), params.get("workers"),
                         initializer=self.initializer)

        def map_fn(fn: Callable[[Any], Any], items: Sequence[Any]) -> list[Result]:
            return pool.map(fn, items, on_result=self._reporter(ctx, len(items), cancel),
                            cancel=cancel)

        ctx.report(fraction=0.0)
        try:
            result = self.solve(params, map_fn, lambda message: ctx.report(message=message))
        finally:
            pool.close()
        ctx.check()
        ctx.report(message="done", fraction=1.0)
        return {**result, "pool": pool.name, "workers": pool.n_workers}

    def _reporter(self, ctx: JobContext, n: int, cancel: threading.Event
                  ) -> Callable[[Result], None]:
        done = [0]

        def on_result(r: Result) -> None:
            done[0] += 1
            objective, status = self.line(r.value) if r.ok else (None, r.error)
            ctx.report(iteration=done[0], objective=objective,
                       message=f"{self.what} {r.index + 1}/{n}: {status}",
                       fraction=min(done[0] / n, 0.99), check=False)
            if ctx.should_stop():
                cancel.set()

        return on_result
