"""Behaviours that could spin (issue 16, item 4): validation refuses a cycle that can take no
cell time without a retry limit, and the executor ends a run that goes round without time
passing, with a clear reason, a small journal and the cell safe. Real state library, real
store, the fake cell."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from _behaviour_states import registry, tree

from engine.behaviours import run as run_module
from engine.behaviours.executor import Executor, RunOptions
from engine.behaviours.journal import StoreSkills, read_journal
from engine.behaviours.validate import check, default_registry
from engine.fake import default_fake_cell
from engine.store import SkillStore

HEAD = ("parameters:\n  pause: {type: number, default: 0.5, min: PMIN, max: 5}\n"
        "userdata:\n  zero: 0\noutcomes: [finished, failed]\nstates:\n")


def _problems(tmp_path: Path, states: str, pmin: str = "0.1") -> list[str]:
    b = tree(tmp_path / "behaviours", "b", HEAD.replace("PMIN", pmin) + states)
    return [str(p) for p in check(b, registry=default_registry(),
                                  skills=StoreSkills(SkillStore(tmp_path / "store")),
                                  cell=default_fake_cell())]


@pytest.mark.parametrize("seconds, pmin, refused", [
    ("0", "0.1", True),
    ("0.0", "0.1", True),
    ("$userdata.zero", "0.1", True),          # unknown before the run: not surely > 0
    ("$param.pause", "0", True),              # the parameter may be 0
    ("0.05", "0.1", False),
    ("$param.pause", "0.1", False),
])
def test_a_cycle_through_a_wait_is_valid_only_when_the_wait_surely_takes_time(
        tmp_path: Path, seconds: str, pmin: str, refused: bool) -> None:
    states = (f"  a: {{type: wait, args: {{seconds: {seconds}}}, transitions: {{done: a, "
              "failed: failed}}\n")
    problems = _problems(tmp_path, states, pmin)
    cycle = [p for p in problems if "cycle a -> a" in p]
    assert bool(cycle) == refused, problems
    if refused:
        assert "a 'wait' of more than 0 s" in cycle[0] and "retry_limit" in cycle[0]


def test_a_run_that_goes_round_without_time_passing_ends_with_the_reason(
        tmp_path: Path) -> None:
    # a loop-safe state that answers at once (the test library's poll): the cycle passes
    # validation, but goes round at one instant of cell time
    b = tree(tmp_path / "behaviours", "b", "userdata:\n  n: 0\noutcomes: [finished, failed]\n"
             "states:\n  a: {type: poll, args: {times: 100000}, transitions: {again: a, done: "
             "finished, failed: failed}}\n")
    store = SkillStore(tmp_path / "store")
    cell = default_fake_cell()
    t0 = time.perf_counter()
    result = Executor(b, cell=cell, store=store, registry=registry(),
                      options=RunOptions()).run()
    wall = time.perf_counter() - t0
    assert result.status == "failed"
    assert "without any time passing" in result.error and "retry_limit" in result.error
    assert result.transitions <= run_module.MAX_TRANSITIONS_AT_ONE_INSTANT + 1
    assert wall < 30.0
    entries = read_journal(store.db, result.run)
    assert entries[-1]["kind"] == "run_ended" and entries[-1]["status"] == "failed"
    assert len(entries) < 10 * run_module.MAX_TRANSITIONS_AT_ONE_INSTANT
    assert not cell.arm.state().moving


def test_the_journal_limit_ends_a_run_that_writes_too_much(tmp_path: Path,
                                                           monkeypatch: pytest.MonkeyPatch
                                                           ) -> None:
    monkeypatch.setattr(run_module, "MAX_JOURNAL_ENTRIES", 300)
    b = tree(tmp_path / "behaviours", "b", HEAD.replace("PMIN", "0.1")
             + "  a: {type: wait, args: {seconds: 0.01}, transitions: {done: a, failed: "
               "failed}}\n")
    store = SkillStore(tmp_path / "store")
    result = Executor(b, cell=default_fake_cell(), store=store, options=RunOptions()).run()
    assert result.status == "failed" and "journal entries, the limit per run" in result.error
