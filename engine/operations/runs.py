"""Run a behaviour in this process: what ``cell run`` does, whoever calls it.

>>> report = run_here(RunRequest("headlight_x07", autonomy="full"), store=store,
...                   behaviours=workspace.behaviours_dir, cells=cells)   # doctest: +SKIP
>>> report.ok, report.last.status                                        # doctest: +SKIP
(True, 'finished')

One call loads the behaviour, types its parameters, takes the cell from an injected
:class:`CellSource` (the composition root builds it; this module knows no cell
implementation), runs it ``repeat`` times (Run@Rate) and stops at the first run that does not
succeed. ``SIGTERM`` and ``SIGINT`` become the executor's safe abort (``aborted``, the cell
safe-stopped) while the runs go on.

A run started by a launcher in another process (:mod:`engine.operations.runs_launch`) is given
the launch's id: everything that refuses the run before the executor holds the cell (no such
behaviour, an invalid one, a bad parameter, the cell unavailable or busy) is recorded against
the launch with its one-line reason, and so is the run id once the executor holds the cell.

Order of steps and what an error does
-------------------------------------
==  =========================================  ==================================================
#   step                                       error
==  =========================================  ==================================================
1   find and parse the behaviour               refused (reported to the launch), raised
2   type ``params`` / ``userdata``, options     refused (reported to the launch), raised
3   ``cells.open()``                           refused (reported to the launch), raised
4   ``cell.reseed(seed_i)`` when the cell      ``cell busy`` (another run holds the run lock,
    draws tolerances per run (not while        a served cell's other client moves it), then
    another run holds the run lock); then      as the executor's refusals below
    ``Executor.run()`` per repetition; its     the first run refused (``cell busy``, validation):
    first journal entry reports the run id     reported to the launch, raised; later: raised
5   ``cells.keep(cell)`` after at least one    raised (the cell is still closed)
    run, ``cells.close(cell)`` always
==  =========================================  ==================================================
"""

from __future__ import annotations

import secrets
import signal
import threading
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ..behaviours import control
from ..behaviours.builtin import FOLDER as BUILTIN
from ..behaviours.executor import Executor, RunOptions, RunResult
from ..behaviours.format import coerce_param, find_behaviour, load_tree
from ..behaviours.operator import OPERATOR_MODES, OperatorMode
from ..behaviours.schema import Behaviour, BehaviourError, check_autonomy
from ..capabilities import SEED_MAX, Reseedable
from ..errors import BadInput, CellBusy, EngineError, excerpt
from ..ports import Cell
from ..store import SkillStore
from . import runs_launch

#: Called with every journal entry of a run as it is recorded (progress display).
EntryListener = Callable[[dict[str, Any]], None]
#: Called with one human line about the runs (``-- run 2/30``, ``run R: finished``).
Note = Callable[[str], None]


def _nothing(cell: Cell) -> None:
    """Default of :attr:`CellSource.keep` and :attr:`CellSource.close`."""


@dataclass(frozen=True)
class CellSource:
    """Where the cell of a run comes from, and what happens to it afterwards.

    Attributes
    ----------
    open : callable
        ``open() -> Cell``: builds or connects to the cell (called once per :func:`run_here`).
    keep : callable
        ``keep(cell)``: persist the cell's state after at least one run (a simulation's state
        file); default nothing.
    close : callable
        ``close(cell)``: release it (always called once the cell was opened); default nothing.
    """

    open: Callable[[], Cell]
    keep: Callable[[Cell], None] = _nothing
    close: Callable[[Cell], None] = _nothing


@dataclass(frozen=True)
class RunRequest:
    """What to run, as an operator gives it (values are text, typed by the behaviour).

    Attributes
    ----------
    behaviour : str
        Behaviour name (a file ``<behaviours>/NAME.yaml``) or a path to a file.
    params : mapping of str to str
        Parameter values as text (``--param K=V``); the behaviour's types apply.
    autonomy : {"off", "low", "high", "full"}
        Granted autonomy level.
    start_at : str or None
        State to start at (dotted inside sub-behaviours).
    userdata : mapping of str to str
        Userdata values as YAML scalars (``--userdata K=V``).
    repeat : int
        Number of runs (>= 1); the runs stop at the first one that does not succeed.
    operator : {"none", "terminal", "store"}
        Who answers operator requests.
    tick : float
        Executor period [s of cell time], > 0.
    seed : int or None
        Seed of the cell's tolerances and noise (:class:`engine.capabilities.Reseedable`, thesis
        4.1.3 Run@Rate): the same seed reproduces a run from the same cell state; None draws a
        fresh one. With ``repeat`` > 1, run i gets :func:`run_seeds` ``(seed, repeat)[i]``.
        Each run's seed is journalled in ``run_started``.
    """

    behaviour: str
    params: Mapping[str, str] = field(default_factory=dict)
    autonomy: str = "high"
    start_at: str | None = None
    userdata: Mapping[str, str] = field(default_factory=dict)
    repeat: int = 1
    operator: OperatorMode = "none"
    tick: float = 0.01
    seed: int | None = None




def fresh_seed() -> int:
    """A seed from the operating system's entropy (a run without ``--seed``)."""
    return secrets.randbits(63)


def run_seeds(base: int, repeat: int) -> list[int]:
    """The seed of each of ``repeat`` runs made from ``base``: ``[base]`` for one run, else
    independent seeds derived from ``(base, i)`` (``numpy.random.SeedSequence``), so that any
    run of a Run@Rate can be made again alone with its journalled seed."""
    if repeat == 1:
        return [int(base)]
    out = []
    for i in range(repeat):
        hi, lo = np.random.SeedSequence([int(base), i]).generate_state(2)
        out.append(((int(hi) << 32) | int(lo)) & SEED_MAX)
    return out


@dataclass(frozen=True)
class RunReport:
    """How the runs of one :func:`run_here` call ended.

    Attributes
    ----------
    results : tuple of RunResult
        One per run made, in order (at least one).
    repeat : int
        Runs asked for.
    """

    results: tuple[RunResult, ...]
    repeat: int

    @property
    def last(self) -> RunResult:
        """The last run made."""
        return self.results[-1]

    @property
    def ok(self) -> bool:
        """Every run asked for was made and succeeded."""
        return len(self.results) == self.repeat and all(r.ok for r in self.results)

    @property
    def failure(self) -> str:
        """One line on why the runs did not succeed ("" when :attr:`ok`)."""
        if self.ok:
            return ""
        last = self.last
        return (f"run {last.run} {last.status}"
                + (f" with outcome {last.outcome!r}" if last.outcome else "")
                + (f": {last.error}" if last.error else ""))

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON: ``ok``, every run, and the last run's fields at the top level."""
        return {"ok": self.ok, "runs": [r.to_dict() for r in self.results],
                **self.last.to_dict()}


def pairs_from_items(items: Sequence[str], what: str) -> list[tuple[str, str]]:
    """``KEY=VALUE`` items as ``(key, value)`` pairs (keys stripped, values as written).

    Raises
    ------
    BadInput
        An item without ``=`` or with an empty key; ``what`` names where it came from
        (``--param``).
    """
    out = []
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise BadInput(f"{what} {excerpt(item)}: expected KEY=VALUE")
        out.append((key.strip(), value))
    return out


def typed_params(tree: Behaviour, raw: Mapping[str, str]) -> dict[str, Any]:
    """Parameter values typed by the behaviour's declarations.

    Raises
    ------
    BadInput
        A parameter the behaviour does not declare, or a value its type refuses.
    """
    out: dict[str, Any] = {}
    for key, text in raw.items():
        spec = tree.parameters.get(key)
        if spec is None:
            raise BadInput(f"--param {excerpt(key)}: behaviour {excerpt(tree.name)} has no "
                           f"parameter {excerpt(key)}; "
                           f"its parameters are {sorted(tree.parameters)}")
        out[key] = coerce_param(spec, text)
    return out


def typed_userdata(raw: Mapping[str, str]) -> dict[str, Any]:
    """Userdata values read as YAML scalars (text that is not YAML stays text)."""
    out: dict[str, Any] = {}
    for key, text in raw.items():
        try:
            out[key] = yaml.safe_load(text) if text else ""
        except yaml.YAMLError:
            out[key] = text
    return out


def load_behaviour(name: str, folder: Path) -> Behaviour:
    """Behaviour ``name`` (or the file at that path) with every sub-behaviour, from
    ``folder``; a name the folder does not have may be a built-in behaviour
    (:mod:`engine.behaviours.builtin`: ``recover``)."""
    try:
        return load_tree(find_behaviour(name, folder), folder)
    except BehaviourError:
        if (BUILTIN / f"{name}.yaml").is_file():
            return load_tree(BUILTIN / f"{name}.yaml", BUILTIN)
        raise


def options_from_request(tree: Behaviour, request: RunRequest) -> RunOptions:
    """The executor's options for ``request`` (validated here, before anything moves)."""
    if request.repeat < 1:
        raise BadInput(f"repeat must be >= 1 run, got {request.repeat}")
    if not request.tick > 0:
        raise BadInput(f"tick must be > 0 s, got {request.tick}")
    if request.seed is not None and not 0 <= request.seed <= SEED_MAX:
        raise BadInput(f"seed must be an integer in [0, {SEED_MAX}], got {request.seed}")
    if request.operator not in OPERATOR_MODES:
        raise BadInput(f"operator {excerpt(request.operator)} is not one of {list(OPERATOR_MODES)}")
    return RunOptions(autonomy=check_autonomy(request.autonomy),
                      params=typed_params(tree, request.params),
                      userdata=typed_userdata(request.userdata), start_at=request.start_at,
                      operator=request.operator, tick=request.tick)


def describe_result(result: RunResult) -> str:
    """``run R: status (outcome): error`` — one line per run."""
    return (f"run {result.run}: {result.status}"
            + (f" ({result.outcome})" if result.outcome else "")
            + (f": {result.error}" if result.error else ""))


def _raise_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt(signal.Signals(signum).name)


@contextmanager
def aborting_on_signals() -> Iterator[None]:
    """While inside: ``SIGTERM`` and ``SIGINT`` raise :class:`KeyboardInterrupt`, which the
    executor turns into a safe abort. Only the main thread can take signals; elsewhere this
    does nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.signal(s, _raise_interrupt) for s in (signal.SIGTERM, signal.SIGINT)}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


class _LaunchReport:
    """Reports a launched run's start to its launch (no-op without a launch id)."""

    def __init__(self, store: SkillStore, launch: str | None, note: Note | None) -> None:
        self.store = store
        self.launch = launch
        self.note = note
        self.started = False

    def refused(self, exc: EngineError) -> None:
        if self.launch is not None and not self.started:
            self._safely(lambda: runs_launch.report_refused(self.store, self.launch or "",
                                                            str(exc), exc.kind))

    def run_started(self, run: str) -> None:
        if self.launch is not None:
            self.started = True
            self._safely(lambda: runs_launch.report_started(self.store, self.launch or "", run))

    def _safely(self, report: Callable[[], None]) -> None:
        try:
            report()
        except (EngineError, OSError) as exc:   # the run goes on; the launch shows "starting"
            if self.note is not None:
                self.note(f"note: could not report to launch {self.launch}: {exc}")


def run_here(request: RunRequest, *, store: SkillStore, behaviours: Path, cells: CellSource,
             listener: EntryListener | None = None, note: Note | None = None,
             launch: str | None = None) -> RunReport:
    """Run ``request`` in this process (see the module docstring for the steps).

    Parameters
    ----------
    request : RunRequest
    store : SkillStore
        The workspace's store (skills, run lock, journal, launches).
    behaviours : Path
        The workspace's behaviour folder.
    cells : CellSource
        The cell, from the composition root.
    listener : callable, optional
        Every journal entry of every run, as it is recorded.
    note : callable, optional
        Human lines: ``-- run i/n`` before each of several runs, :func:`describe_result`
        after each.
    launch : str, optional
        Id of the launch this process was started for: refusals and the run id are recorded
        against it (:mod:`engine.operations.runs_launch`).

    Raises
    ------
    BehaviourError, BadInput, NotFound
        The behaviour, its parameters or the options cannot be used (nothing moved).
    CellBusy
        Another run holds the cell.
    EngineError
        The cell could not be opened.
    """
    reporter = _LaunchReport(store, launch, note)
    try:
        tree = load_behaviour(request.behaviour, behaviours)
        options = options_from_request(tree, request)
        cell = cells.open()
    except EngineError as exc:
        reporter.refused(exc)
        raise
    results: list[RunResult] = []
    seeds = run_seeds(fresh_seed() if request.seed is None else request.seed, request.repeat)
    if request.seed is not None and not isinstance(cell, Reseedable) and note is not None:
        note("note: this cell draws no tolerances per run (the fake cell, served or not); "
             "--seed is journalled but changes nothing")
    try:
        with aborting_on_signals():
            for i in range(request.repeat):
                if request.repeat > 1 and note is not None:
                    note(f"-- run {i + 1}/{request.repeat}")
                if isinstance(cell, Reseedable):
                    _reseed(cell, seeds[i], store, reporter)
                results.append(_run_once(tree, cell, store, replace(options, seed=seeds[i]),
                                         listener, reporter))
                if note is not None:
                    note(describe_result(results[-1]))
                if not results[-1].ok:
                    break
    finally:
        try:
            if results:
                cells.keep(cell)
        finally:
            cells.close(cell)
    return RunReport(tuple(results), request.repeat)


def _reseed(cell: Reseedable, seed: int, store: SkillStore, reporter: _LaunchReport) -> None:
    """Draw the run's tolerances from ``seed``, unless another run holds the run lock (the
    refusal the executor's :func:`~engine.behaviours.control.acquire` would give, taken before
    the housing is placed anew under that run: a cell server's other client)."""
    try:
        for live in control.live_status(store.db):
            if live.get("status") == "running" and not live["stale"]:
                raise CellBusy(control.busy_message(live))
        cell.reseed(seed)
    except EngineError as exc:
        reporter.refused(exc)
        raise


def _run_once(tree: Behaviour, cell: Cell, store: SkillStore, options: RunOptions,
              listener: EntryListener | None, reporter: _LaunchReport) -> RunResult:
    """One executor run; its first journal entry (the executor holds the cell and has its
    run id by then) is reported to the launch."""
    executor: Executor | None = None
    first = True

    def on_entry(entry: dict[str, Any]) -> None:
        nonlocal first
        if first and executor is not None:
            first = False
            reporter.run_started(executor.run_id)
        if listener is not None:
            listener(entry)

    executor = Executor(tree, cell=cell, store=store, options=options, listener=on_entry)
    try:
        return executor.run()
    except EngineError as exc:
        reporter.refused(exc)
        raise


__all__ = ["SEED_MAX", "CellSource", "EntryListener", "Note", "RunReport", "RunRequest",
           "aborting_on_signals", "describe_result", "fresh_seed", "load_behaviour",
           "options_from_request", "pairs_from_items", "run_here", "run_seeds", "typed_params",
           "typed_userdata"]
