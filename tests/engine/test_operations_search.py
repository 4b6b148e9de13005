"""A headless recorded run (engine.operations.search) on the engine's fake cell: samples at
every tick, the cycle time, the failure reason from the run journal, failing steps as
results. (On the simulated cell, with the torque sum: tests/sim/test_layout_search.py.)"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from numpy.typing import ArrayLike

from engine.fake import FakeCell, default_fake_cell
from engine.operations.search import RecordingClock, evaluate
from engine.ports import Cell

#: The example skills are taught once per test process on a fresh fake cell.
TEACH = {"teach_key": "fake-cell-tests", "teach_on": default_fake_cell}


def joints(cell: Cell) -> Callable[[], ArrayLike]:
    return lambda: cell.arm.state().q


def test_a_run_is_sampled_at_every_tick() -> None:
    rec = evaluate(default_fake_cell, "reposition_rail", params={}, sample=joints, **TEACH)
    assert rec.ok and rec.reason == "", rec.reason
    assert rec.q.shape == (rec.t.size, 7) and rec.t.size > 100
    steps = np.diff(rec.t)
    assert np.all(steps > 0) and np.allclose(steps, 0.01)   # RunOptions.tick of cell time
    assert rec.cycle_time == pytest.approx(rec.t[-1] - rec.t[0])
    assert np.ptp(rec.q, axis=0).max() > 0.1                 # the arm moved


def test_the_recording_clock_is_the_cells_time() -> None:
    cell = default_fake_cell()
    clock = RecordingClock(cell.clock, joints(cell))
    clock.sleep(0.25)
    clock.sleep(0.0)
    assert clock.t == [0.0, 0.25, 0.25] and clock.now() == cell.clock.now() == 0.25
    assert len(clock.q) == 3


def _colliding() -> FakeCell:
    cell = default_fake_cell()
    cell.inject_fault("collision")                  # the next arm motion stops half-way
    return cell


def test_a_failed_run_has_the_states_reason_and_its_time() -> None:
    rec = evaluate(_colliding, "reposition_rail", params={}, sample=joints, **TEACH)
    assert not rec.ok and rec.cycle_time is not None and rec.cycle_time > 0
    state, _, why = rec.reason.partition(": ")
    assert state and why and "collision" in rec.reason.lower(), rec.reason


def test_a_step_that_raises_is_the_reason() -> None:
    def broken() -> Cell:
        raise RuntimeError("no physics today")

    rec = evaluate(broken, "reposition_rail", params={}, sample=joints, **TEACH)
    assert (rec.ok, rec.reason, rec.cycle_time) == (
        False, "build: RuntimeError: no physics today", None)
    assert rec.t.size == 0
    rec = evaluate(default_fake_cell, "no_such_behaviour", params={}, sample=joints, **TEACH)
    assert rec.reason.startswith("run: ") and "no_such_behaviour" in rec.reason
    rec = evaluate(default_fake_cell, "reposition_rail", params={"nope": 1}, sample=joints,
                   **TEACH)
    assert rec.reason.startswith("run: ") and rec.cycle_time is None
