"""The behaviour machine: every state change reaches ``after_change`` through the machine's own
``after_state_change`` callback, and an included behaviour that ends reports its outcome in the
including behaviour through the ``on_final`` callback of its final state (no loop of ours)."""

from __future__ import annotations

from pathlib import Path

import pytest
from _behaviour_states import tree
from transitions import MachineError

from engine.behaviours.machine import BehaviourMachine, Hop

TOP = """\
outcomes: [finished, failed]
states:
  p: {type: behaviour, behaviour: mid, transitions: {fin: q, bad: failed}}
  q: {type: step, transitions: {done: finished, failed: failed}}
"""
MID = """\
outcomes: [fin, bad]
states:
  m: {type: behaviour, behaviour: leaf, transitions: {ok: fin, no: bad}}
"""
LEAF = """\
outcomes: [ok, no]
states:
  x: {type: step, transitions: {done: ok, failed: no}}
"""


@pytest.fixture
def machine(tmp_path: Path) -> BehaviourMachine:
    return BehaviourMachine(tree(tmp_path, "top", TOP, mid=MID, leaf=LEAF))


def test_an_outcome_that_ends_nested_behaviours_is_followed_to_the_next_leaf(
        machine: BehaviourMachine) -> None:
    hops: list[Hop] = []
    machine.after_change = hops.append
    assert machine.state == "p.m.x"
    machine.fire("done")
    assert machine.state == "q" and machine.finished() is None
    assert hops == [Hop("p.m.x", "done", "p.m.ok", False), Hop("p.m", "ok", "p.fin", False),
                    Hop("p", "fin", "q", False)]
    machine.fire("done", forced=True)
    assert hops[-1] == Hop("q", "done", "finished", True)
    assert machine.finished() == "finished"


def test_forced_is_passed_to_every_hop_of_one_outcome(machine: BehaviourMachine) -> None:
    hops: list[Hop] = []
    machine.after_change = hops.append
    machine.fire("failed", forced=True)
    assert [(h.dest, h.forced) for h in hops] == [("p.m.no", True), ("p.bad", True),
                                                  ("failed", True)]
    assert machine.finished() == "failed"


def test_an_outcome_the_state_does_not_have_raises_and_nothing_changes(
        machine: BehaviourMachine) -> None:
    machine.fire("done")
    hops: list[Hop] = []
    machine.after_change = hops.append
    with pytest.raises(MachineError):
        machine.fire("ok")  # an outcome of p.m, not of q
    with pytest.raises(AttributeError):
        machine.fire("nope")  # nobody's outcome
    assert machine.state == "q" and hops == []
