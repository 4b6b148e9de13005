"""Mermaid diagrams of behaviours, and the operators (terminal, store, headless)."""

from __future__ import annotations

import io
import time
from pathlib import Path

import pytest
from _behaviour_states import tree

from engine.behaviours.graph import mermaid
from engine.behaviours.operator import (
    HeadlessOperator,
    OperatorUnavailable,
    StoreOperator,
    TerminalOperator,
)

TEXT = """\
outcomes: [finished, failed]
states:
  a:
    type: step
    transitions: {done: sub, failed: failed}
    autonomy: {done: full}
  sub:
    type: behaviour
    behaviour: inner
    retry_limit: 1
    transitions: {ok: finished, bad: a}
"""
INNER = "outcomes: [ok, bad]\nstates:\n  x: {type: step, transitions: {done: ok, failed: bad}}\n"


def test_mermaid_has_every_state_edge_and_autonomy(tmp_path: Path) -> None:
    text = mermaid(tree(tmp_path, "b", TEXT, inner=INNER), current="sub.x")
    lines = text.splitlines()
    assert lines[0] == "stateDiagram-v2"
    assert "    [*] --> a" in lines
    assert "    a --> sub: done [full]" in lines
    assert "    sub --> a: bad" in lines and "    sub --> __out__finished: ok" in lines
    assert any(line.strip() == "sub__x --> sub____out__ok: done" for line in lines)
    assert "    class sub__x current" in lines
    assert text.count("{") == text.count("}")


def test_terminal_operator_reads_the_answer_without_blocking() -> None:
    out = io.StringIO()
    op = TerminalOperator(stream_in=io.StringIO("y\n"), stream_out=out)
    rid = op.request_confirmation("load the part")
    for _ in range(200):
        if op.answer(rid) is not None:
            break
        time.sleep(0.005)
    assert op.answer(rid) is True and "load the part [y/N]" in out.getvalue()


def test_store_operator_answers_in_order_and_headless_refuses() -> None:
    seen: list[str] = []
    op = StoreOperator(lambda rid, msg: seen.append(rid))
    a, b = op.request_confirmation("one"), op.request_confirmation("two")
    assert op.answer(a) is None and op.pending() == {a: "one", b: "two"}
    assert op.deliver(False) == a and op.deliver(True, b) == b
    assert (op.answer(a), op.answer(b), seen) == (False, True, [a, b])
    with pytest.raises(KeyError):
        op.deliver(True)
    with pytest.raises(OperatorUnavailable, match="--autonomy"):
        HeadlessOperator().request_confirmation("x")
