"""Run a behaviour headless on a freshly built cell and record it: one evaluation of a layout
search (thesis 3.2.2).

:func:`evaluate` builds the cell with an injected factory, takes the example behaviours and
their skills (:func:`engine.behaviours.examples.install_examples`: taught on that cell, or once
per process on another cell and kept warm), and runs the behaviour with ``autonomy="full"``
and nobody to answer operator requests (:func:`run_recorded`). While it runs, the joint
positions are sampled after every advance of the cell's clock (every control tick): the
executor gets a view of the cell whose clock records (:class:`RecordingClock`), the cell itself
is not changed. The result (:class:`RecordedRun`) has the samples, the cycle time (cell time
from the start of the run to its end, or to the failure) and, when the run did not succeed,
the reason: the run's error, else the failed state's device message from the run journal,
else the cell's last error event, prefixed with the state (``"pick_screwdriver: ... the
Cartesian path leaves the arm's reach"``). A step that raises is a result too, prefixed with
the step: ``build:``, ``teach:`` or ``run:``.

What the cell is (which component moved where) and what the samples mean (the torque sum
(3.24)) is the simulation's business (:mod:`sim.search`).
"""

from __future__ import annotations

import atexit
import shutil
import tempfile
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from engine.behaviours.examples import install_examples
from engine.behaviours.executor import Executor
from engine.behaviours.format import load_tree
from engine.behaviours.journal import read_journal
from engine.behaviours.runs import RunOptions, RunResult
from engine.behaviours.schema import Behaviour
from engine.capabilities import Closeable
from engine.clocked_cell import ClockedCell
from engine.parallel import warm
from engine.ports import Cell, Clock
from engine.store import SkillStore

__all__ = ["RecordedRun", "RecordingClock", "behaviour_file", "evaluate", "failure_reason",
           "run_recorded", "taught_examples"]

FloatArray = NDArray[np.float64]
#: Makes a sampler of one cell: ``sample(cell)() -> q`` (n,) [rad], read at every tick.
SamplerFactory = Callable[[Cell], Callable[[], ArrayLike]]


@dataclass(frozen=True)
class RecordedRun:
    """One headless run and its samples.

    Attributes
    ----------
    ok : bool
        The behaviour finished with its success outcome.
    reason : str
        Why not (see the module docstring); "" when ok.
    cycle_time : float or None
        Cell time of the run [s], up to the failure; None when it never started.
    t : ndarray, shape (K,)
        Cell time of every sample [s], the start of the run first.
    q : ndarray, shape (K, n)
        The sampled joint positions [rad].
    """

    ok: bool
    reason: str
    cycle_time: float | None
    t: FloatArray
    q: FloatArray


class RecordingClock:
    """A cell's clock that samples ``sample()`` at its creation and after every ``sleep``.

    Parameters
    ----------
    clock : Clock
        The cell's clock (time passes only through it).
    sample : callable
        Returns the joint positions (n,) [rad].
    """

    def __init__(self, clock: Clock, sample: Callable[[], ArrayLike]) -> None:
        self._clock = clock
        self._sample = sample
        self.t: list[float] = [float(clock.now())]
        self.q: list[ArrayLike] = [sample()]

    def now(self) -> float:
        """The cell's time [s]."""
        return float(self._clock.now())

    def sleep(self, seconds: float) -> None:
        """Let ``seconds`` pass on the cell's clock, then sample."""
        self._clock.sleep(seconds)
        self.t.append(self.now())
        self.q.append(self._sample())


def behaviour_file(root: Path, sequence: str) -> Path:
    """The behaviour file of ``sequence``: a ``.yaml`` path as given, else the example of that
    name in ``root/behaviours`` (where sub-behaviours are looked up either way)."""
    path = Path(sequence)
    return path if path.suffix in (".yaml", ".yml") else root / "behaviours" / f"{sequence}.yaml"


def failure_reason(store: SkillStore, result: RunResult, cell: Cell) -> str:
    """``"<last state>: <why>"`` of a run that did not succeed (see the module docstring)."""
    why = str(result.error or "")
    if not why:
        failed = [e for e in read_journal(store.db, result.run)
                  if e.get("kind") in ("state_failed", "error")]
        if failed:
            why = str(failed[-1].get("error", ""))
    if not why:
        errors = [e for e in cell.drain_events() if e.level == "error"]
        why = errors[-1].message if errors else f"{result.status}/{result.outcome}"
    return f"{result.last_state}: {why}"


def run_recorded(tree: Behaviour, cell: Cell, store: SkillStore, *,
                 params: Mapping[str, Any], sample: Callable[[], ArrayLike]) -> RecordedRun:
    """Run ``tree`` to its end with ``autonomy="full"``, sampling ``sample()`` at every tick.

    Raises
    ------
    BehaviourError, BadInput
        The behaviour or its parameters are not valid (nothing moved).
    """
    clock = RecordingClock(cell.clock, sample)
    result = Executor(tree, cell=ClockedCell(cell, clock), store=store,
                      options=RunOptions(autonomy="full", params=dict(params))).run()
    reason = "" if result.ok else failure_reason(store, result, cell)
    return RecordedRun(bool(result.ok), reason, clock.t[-1] - clock.t[0],
                       np.asarray(clock.t, dtype=np.float64),
                       np.stack([np.asarray(q, dtype=np.float64) for q in clock.q]))


def _close(cell: Cell) -> None:
    if isinstance(cell, Closeable):
        cell.close()


def taught_examples(key: str, make_cell: Callable[[], Cell]) -> tuple[Path, SkillStore]:
    """A temporary workspace ``(root, store)`` with the example behaviours installed and their
    skills taught on ``make_cell()``'s cell; built once per process and ``key`` (name the
    cell's configuration in it), removed when the process exits."""

    def build() -> tuple[Path, SkillStore]:
        root = Path(tempfile.mkdtemp(prefix="cell-search-"))
        atexit.register(shutil.rmtree, root, True)
        store = SkillStore(root / "store")
        cell = make_cell()
        try:
            install_examples(root, store, cell)
        finally:
            _close(cell)
        return root, store

    taught: tuple[Path, SkillStore] = warm(f"search-workspace-{key}", build)
    return taught


def evaluate(make_cell: Callable[[], Cell], sequence: str, *, params: Mapping[str, Any],
             sample: SamplerFactory, teach_key: str = "",
             teach_on: Callable[[], Cell] | None = None) -> RecordedRun:
    """Build a cell, teach the example skills, run ``sequence`` headless and record it.

    Parameters
    ----------
    make_cell : callable
        Builds the cell to run on (closed afterwards when it is :class:`Closeable`).
    sequence : str
        An example behaviour's name, or a behaviour file (``.yaml``).
    params : mapping
        Behaviour parameters.
    sample : callable
        ``sample(cell)`` returns the joint-position sampler of that cell.
    teach_key, teach_on : str, callable, optional
        Teach the skills once per process on ``teach_on()``'s cell and keep them
        (:func:`taught_examples` with ``teach_key``); None: teach them on the run's own cell.

    Returns
    -------
    RecordedRun
        Never raises for a failure of the cell, the teaching or the run: it is the reason.
    """
    step = "build"
    cell: Cell | None = None
    try:
        cell = make_cell()
        with tempfile.TemporaryDirectory(prefix="cell-search-") as tmp:
            step = "teach"
            if teach_on is None:
                root, store = Path(tmp), SkillStore(Path(tmp) / "store")
                install_examples(root, store, cell)
            else:
                root, store = taught_examples(teach_key, teach_on)
            step = "run"
            tree = load_tree(behaviour_file(root, sequence), root / "behaviours")
            return run_recorded(tree, cell, store, params=params, sample=sample(cell))
    except Exception as exc:  # a cell that cannot be built, taught or run is a result
        return RecordedRun(False, f"{step}: {type(exc).__name__}: {exc}", None,
                           np.zeros(0), np.zeros((0, 0)))
    finally:
        if cell is not None:
            _close(cell)
