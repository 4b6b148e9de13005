"""Interrupt every example sequence at random moments (preempt and abort), recover, then run
X82 and X07 to ``finished`` — on the simulated cell, through the executor and the store.

One simulated cell and workspace per module; each case starts from whatever the previous one
left (that is the point: recovery from *any* state). ``CELL_RECOVERY_ROUNDS`` (default 2)
sets the interruptions per sequence; the moments are drawn from a seeded generator, so a
failure names a reproducible case.
"""

from __future__ import annotations

import os
import random
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from engine import programs
from engine.behaviours import control
from engine.behaviours.examples import install_examples
from engine.behaviours.executor import Executor, RunOptions, RunResult
from engine.behaviours.format import load_tree
from engine.operations.recover import recover_here, survey_cell
from engine.operations.runs import CellSource
from engine.store import SkillStore

#: Example sequence -> its cycle time on the simulated cell [s of cell time] (roughly).
SEQUENCES = {"headlight_x82": 126.0, "headlight_x07": 246.0, "reposition_rail": 39.0,
             "screw_round_part": 46.0}
ROUNDS = int(os.environ.get("CELL_RECOVERY_ROUNDS", "2"))


@dataclass
class Cell:
    root: Path
    store: SkillStore
    cell: object


@pytest.fixture(scope="module")
def sim(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Cell]:
    sim_cell = pytest.importorskip("sim.cell")
    root = tmp_path_factory.mktemp("ws")
    store = SkillStore(root / "store")
    with sim_cell.make_sim_cell(None, 0) as cell:
        install_examples(root, store, cell)
        yield Cell(root, store, cell)


def _run(c: Cell, name: str, at: float | None = None, command: str = "preempt") -> RunResult:
    """Run ``name``; with ``at``, send ``command`` once ``at`` s of cell time have passed."""
    tree = load_tree(c.root / "behaviours" / f"{name}.yaml", c.root / "behaviours")
    cell = c.cell
    t0 = cell.clock.now()
    done = threading.Event()

    def trigger() -> None:
        while not done.is_set():
            if cell.clock.now() - t0 >= at:
                control.send_command(c.store.db, cell.name, "", command, user="tester")
                return
            time.sleep(0.002)

    if at is not None:
        threading.Thread(target=trigger, daemon=True).start()
    try:
        return Executor(tree, cell=cell, store=c.store,
                        options=RunOptions(autonomy="full", tick=0.05)).run()
    finally:
        done.set()


def _cases() -> list[tuple[str, str, float]]:
    rng = random.Random(13)
    out = []
    for name, cycle in SEQUENCES.items():
        for k in range(ROUNDS):
            out.append((name, "abort" if k % 2 else "preempt", round(rng.uniform(0.3, cycle), 2)))
    return out


@pytest.mark.slow
@pytest.mark.parametrize(("name", "command", "at"), _cases(),
                         ids=[f"{n}-{c}-{a}s" for n, c, a in _cases()])
def test_interrupt_recover_then_x82_and_x07_finish(sim: Cell, name: str, command: str,
                                                   at: float) -> None:
    stopped = _run(sim, name, at, command)
    assert stopped.status in ("preempted", "aborted", "finished"), stopped
    before = survey_cell(sim.cell)
    report = recover_here(store=sim.store, cells=CellSource(open=lambda: sim.cell))
    assert report.ok, (before.lines(), report.failure)
    after = programs.survey(sim.cell)
    assert after == [], [f.line() for f in after]
    for nxt in ("headlight_x82", "headlight_x07"):
        result = _run(sim, nxt)
        assert (result.status, result.outcome) == ("finished", "finished"), \
            (name, command, at, before.lines(), nxt, result)
