"""Running layout jobs in ``cell worker``: progress records and cancellation around a solver.

The solvers are the simulation's (fixture layout optimisation, thesis 3.1; layout search,
3.2.2) and come in as plain callables; this module turns what they report into the job's
progress (:meth:`engine.jobs.JobContext.report`) and the operator's cancel into a stop:

* :func:`run_layout` -- kind ``"layout"``: one optimisation, one progress record per IPOPT
  iteration (objective, largest scaled constraint violation in m or rad, the iteration
  counted over all starts and collision rounds; throttled by the job context) with where the
  solver is (``"start 3/8, iteration 41"``); ``fraction`` grows monotonically with the
  rounds, starts and iterations done (:class:`IterationProgress`). A cancel stops IPOPT at its
  next iteration (``User_Requested_Stop``) and the job right after.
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
from engine.jobs import JobContext, figure
from engine.parallel import Result, make_pool

__all__ = ["LAYOUT", "LAYOUT_BATCH", "LAYOUT_MULTISTART", "LAYOUT_SEARCH", "IterationProgress",
           "Optimiser", "PoolJob", "PoolSolver", "round_span", "run_layout"]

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
                 on_iteration: Callable[[int, float, float], bool],
                 on_stage: Callable[[str, int, int | None, int, int], None]
                 ) -> dict[str, Any]:
        """Solve the problem in ``params``; ``on_stage(phase, round, rounds, start, starts)``
        before each solve (phase ``"start"``, ``"elastic"`` or ``"restart"``; ``rounds`` None
        when the number of collision rounds is not known in advance);
        ``on_iteration(iteration, objective, violation)`` after every IPOPT iteration
        (iteration 0 begins a solve) returns True to stop."""
        ...


class PoolSolver(Protocol):
    """The solver of a pool job (e.g. :func:`sim.layout.jobs.multistart_job`)."""

    def __call__(self, params: dict[str, Any], map_fn: TaskMap,
                 progress: Callable[[str], None]) -> dict[str, Any]:
        """Solve the job in ``params``, running its tasks with ``map_fn``."""
        ...


#: Share of the progress bar the first collision round gets when the number of rounds is not
#: known in advance (the plain programme (3.17), without collision rows: the cheap one); each
#: later round gets half of what is left.
FIRST_ROUND_SHARE = 0.25
#: Iterations a start is expected to take before any start finished (then: their mean).
EXPECTED_ITERATIONS = 30.0


def round_span(round_: int, rounds: int | None) -> tuple[float, float]:
    """The part ``[lo, hi)`` of the progress bar that collision round ``round_`` covers.

    With a known number of rounds each gets an equal part; with None (a few, known only at
    the end) round 0 gets :data:`FIRST_ROUND_SHARE` and every later one half of what is
    left, so the bar never reaches 1 before the job ends and never goes back.
    """
    if rounds is not None:
        n = max(int(rounds), 1)
        r = min(round_, n - 1)
        return r / n, (r + 1) / n
    if round_ <= 0:
        return 0.0, FIRST_ROUND_SHARE
    rest = 1.0 - FIRST_ROUND_SHARE
    return 1.0 - rest * 0.5 ** (round_ - 1), 1.0 - rest * 0.5 ** round_


class IterationProgress:
    """The progress of a ``"layout"`` job from its solver's stages and IPOPT iterations.

    ``fraction`` is monotone and below 1 until the job ends: the collision round's part of
    the bar (:func:`round_span`), split equally over its K starts; within a start the share
    ``i / (i + n)`` of its part after i iterations, n the mean iterations of the starts done
    so far (:data:`EXPECTED_ITERATIONS` before the first). The message says where the solver
    is: ``"start 3/8, iteration 41"`` (``"round 2, start 1/1, iteration 7"`` with collision
    rounds, ``"elastic re-solve 1/2"``). Records are throttled by the job context.

    Parameters
    ----------
    ctx : JobContext
    n_solves : int
        Starts K expected per round (until the solver says otherwise).
    """

    def __init__(self, ctx: JobContext, n_solves: int) -> None:
        self.ctx = ctx
        self.iterations = 0
        self.phase, self.round, self.rounds = "start", 0, 1
        self.start, self.starts = 0, max(int(n_solves), 1)
        self.rounds_known = True
        self.fraction = 0.0
        self._it = 0
        self._done_its: list[int] = []

    def stage(self, phase: str, round_: int, rounds: int | None, start: int,
              starts: int) -> None:
        """The solver begins a solve (see :class:`Optimiser`)."""
        if self.phase == "start" and self._it:
            self._done_its.append(self._it)
        self.phase, self.round, self.start = phase, int(round_), int(start)
        self.rounds_known = rounds is not None
        self.rounds = 1 if rounds is None else int(rounds)
        if phase == "start":
            self.starts = max(int(starts), 1)
        self._it = 0
        self._write(self._fraction(), None, None, check=True)

    def __call__(self, iteration: int, objective: float, violation: float) -> bool:
        self.iterations += 1
        self._it = int(iteration) + 1
        self._write(self._fraction(), objective, violation, check=False)
        return self.ctx.should_stop()

    def _fraction(self) -> float:
        lo, hi = round_span(self.round, self.rounds if self.rounds_known else None)
        if self.phase != "start":   # elastic re-solve, restart: the round's last part
            return lo + 0.95 * (hi - lo)
        n = (sum(self._done_its) / len(self._done_its)) if self._done_its else \
            EXPECTED_ITERATIONS
        within = self._it / (self._it + max(n, 1.0))
        return lo + (hi - lo) * min((self.start + within) / self.starts, 0.95)

    def text(self) -> str:
        """Where the solver is, in a few words."""
        where = f"round {self.round + 1}, " if not self.rounds_known or self.rounds > 1 else ""
        if self.phase == "elastic":
            what = f"elastic re-solve {self.start + 1}/2"
        elif self.phase == "restart":
            what = "restart from the elastic point"
        else:
            what = f"start {self.start + 1}/{self.starts}"
        return f"{where}{what}, iteration {self._it}" if self._it else f"{where}{what}"

    def _write(self, fraction: float, objective: float | None, violation: float | None, *,
               check: bool) -> None:
        self.fraction = max(self.fraction, min(fraction, 0.99))
        try:
            self.ctx.report(iteration=self.iterations or None, objective=objective,
                            violation=violation, message=self.text(),
                            fraction=self.fraction, check=False)
        except EngineError as exc:  # store busy: skip this record, never raise into IPOPT
            log.warning("progress not written: %s", exc)
        if check:
            self.ctx.check()


def run_layout(ctx: JobContext, *, optimise: Optimiser) -> dict[str, Any]:
    """Runner of ``"layout"`` jobs: ``optimise(ctx.params, ...)`` with progress and cancel.

    ``ctx.params["starts"]`` (K) sizes the progress until the solver names its stages.
    Returns what ``optimise`` returns (a layout solution mapping); raises
    :class:`~engine.jobs.JobCancelled` when the operator cancelled.
    """
    hook = IterationProgress(ctx, int(ctx.params.get("starts") or 1))
    ctx.report(fraction=0.0)
    result = optimise(ctx.params, progress=lambda message: ctx.report(message=message),
                      on_iteration=hook, on_stage=hook.stage)
    ctx.check()
    ctx.report(message=f"done: {result['status']}, objective {figure(result['objective'])}",
               objective=result["objective"], fraction=1.0)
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
