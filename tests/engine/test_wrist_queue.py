"""One wrist model for both twins: the fake cell's and the simulated cell's wrist queue the same
events for the same presses (thesis 2.3.1: switches 1 and 2 toggle, buttons A and B are
momentary; the LEDs are outputs only)."""

from __future__ import annotations

import threading
from collections.abc import Iterator
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from engine.errors import BadInput
from engine.events import WRIST_INPUTS, WRIST_SWITCHES, WristEvent, WristEventQueue
from engine.fake import default_fake_cell

TWINS = ("fake", "sim")


def _make(twin: str) -> Any:
    if twin == "fake":
        return default_fake_cell()
    sim_cell = pytest.importorskip("sim.cell")
    return sim_cell.make_sim_cell(config=None, seed=0)


@pytest.fixture(params=TWINS)
def cell(request: pytest.FixtureRequest) -> Iterator[Any]:
    c = _make(request.param)
    yield c
    close = getattr(c, "close", None)
    if callable(close):
        close()


@pytest.fixture(scope="module")
def twins() -> Iterator[dict[str, Any]]:
    """One fake and one sim cell, reused across hypothesis examples (state is re-read)."""
    cells = {t: _make(t) for t in TWINS}
    yield cells
    for c in cells.values():
        close = getattr(c, "close", None)
        if callable(close):
            close()


def _shape(events: list[WristEvent]) -> list[tuple[str, bool, str, str]]:
    return [(e.input, e.value, e.source, e.user) for e in events]


# -- examples, on each twin -------------------------------------------------------------------
def test_both_twins_use_the_shared_queue(cell: Any) -> None:
    assert isinstance(cell.wrist, WristEventQueue)


def test_a_press_flips_a_switch_and_a_value_sets_it(cell: Any) -> None:
    w = cell.wrist
    assert w.switches() == {"switch1": False, "switch2": False}
    w.press("switch1")
    w.press("switch1")
    w.press("switch2", True)
    w.press("switch2", True)  # asked for again: queued again, position unchanged
    w.toggle("switch2", False, source="wrist", user="op")
    assert _shape(w.poll()) == [("switch1", True, "script", ""), ("switch1", False, "script", ""),
                                ("switch2", True, "script", ""), ("switch2", True, "script", ""),
                                ("switch2", False, "wrist", "op")]
    assert w.switches() == {"switch1": False, "switch2": False}
    assert w.poll() == []


def test_buttons_are_momentary(cell: Any) -> None:
    w = cell.wrist
    w.press("button_a")
    w.press("button_b", True, source="keyboard", user="t")
    assert _shape(w.poll()) == [("button_a", True, "script", ""),
                                ("button_b", True, "keyboard", "t")]
    with pytest.raises(BadInput, match="momentary"):
        w.press("button_a", False)
    with pytest.raises(BadInput, match="switch"):
        w.toggle("button_b", True)
    assert w.poll() == [] and w.switches() == {"switch1": False, "switch2": False}


def test_events_are_stamped_with_the_cell_clock(cell: Any) -> None:
    cell.clock.sleep(0.5)
    t = cell.clock.now()
    event = cell.wrist.press("switch1")
    assert event.time == pytest.approx(t) and cell.wrist.poll() == [event]


def test_leds_are_outputs_only(cell: Any) -> None:
    w = cell.wrist
    assert w.leds() == dict.fromkeys(WRIST_INPUTS, False)
    w.set_led("switch1", True)
    w.set_led("button_b", 1)
    leds = w.leds()
    assert leds == {"switch1": True, "switch2": False, "button_a": False, "button_b": True}
    assert all(type(v) is bool for v in leds.values())
    leds["switch2"] = True  # a copy: the caller cannot change the wrist
    assert not w.leds()["switch2"]
    assert w.poll() == [] and w.switches() == {"switch1": False, "switch2": False}


@pytest.mark.parametrize("call", ["press", "toggle", "set_led"])
def test_unknown_inputs_are_refused_with_the_list(cell: Any, call: str) -> None:
    args: tuple[Any, ...] = ("knob",) if call == "press" else ("knob", True)
    with pytest.raises(BadInput, match="switch1"):
        getattr(cell.wrist, call)(*args)
    assert cell.wrist.poll() == []


def test_no_flip_is_lost_between_two_threads(cell: Any) -> None:
    w = cell.wrist
    n = 500

    def flip() -> None:
        for _ in range(n):
            w.press("switch1")

    threads = [threading.Thread(target=flip) for _ in range(2)]
    for th in threads:
        th.start()
    got: list[WristEvent] = []
    while any(th.is_alive() for th in threads):
        got += w.poll()
    for th in threads:
        th.join()
    got += w.poll()
    assert len(got) == 2 * n
    assert [e.value for e in got] == [i % 2 == 0 for i in range(2 * n)]
    assert w.switches()["switch1"] is False


# -- property: both twins and a reference model agree -----------------------------------------
_OP = st.one_of(
    st.tuples(st.just("press"), st.sampled_from(WRIST_INPUTS),
              st.sampled_from([None, True, False])),
    st.tuples(st.just("toggle"), st.sampled_from(WRIST_INPUTS), st.booleans()),
    st.tuples(st.just("set_led"), st.sampled_from(WRIST_INPUTS), st.booleans()),
    st.tuples(st.just("poll"), st.just("switch1"), st.none()),
)


def _reference(switches: dict[str, bool], leds: dict[str, bool], op: tuple[str, str, Any]
               ) -> tuple[str, Any]:
    """The thesis wrist written out by hand: ("event", (input, value)), ("refused", None) or
    ("none", None)."""
    call, which, value = op
    if call == "set_led":
        leds[which] = value
        return "none", None
    if call == "poll":
        return "none", None
    is_switch = which in ("switch1", "switch2")
    if call == "toggle" and not is_switch:
        return "refused", None
    if not is_switch:
        return ("refused", None) if value is False else ("event", (which, True))
    switches[which] = (not switches[which]) if value is None else value
    return "event", (which, switches[which])


@settings(max_examples=50, deadline=None)
@given(ops=st.lists(_OP, max_size=30))
def test_the_twins_agree_with_the_thesis_wrist(twins: dict[str, Any],
                                               ops: list[tuple[str, str, Any]]) -> None:
    for c in twins.values():
        c.wrist.poll()
    start = twins["fake"].wrist.switches()
    for c in twins.values():  # align the sim with the fake's positions left by earlier examples
        for s in WRIST_SWITCHES:
            c.wrist.toggle(s, start[s])
        c.wrist.poll()
    switches: dict[str, bool] = dict(start)
    leds: dict[str, bool] = dict(twins["fake"].wrist.leds())
    for c in twins.values():
        for k, v in leds.items():
            c.wrist.set_led(k, v)
    expected: list[tuple[str, bool]] = []
    seen: dict[str, list[tuple[str, bool]]] = {t: [] for t in twins}
    for op in ops:
        kind, payload = _reference(switches, leds, op)
        if payload is not None:
            expected.append(payload)
        call, which, value = op
        for t, c in twins.items():
            if call == "poll":
                seen[t] += [(e.input, e.value) for e in c.wrist.poll()]
                continue
            args: tuple[Any, ...] = (which,) if value is None else (which, value)
            if kind == "refused":
                with pytest.raises(BadInput):
                    getattr(c.wrist, call)(*args)
            else:
                getattr(c.wrist, call)(*args)
    for t, c in twins.items():
        seen[t] += [(e.input, e.value) for e in c.wrist.poll()]
        assert seen[t] == expected, t
        assert c.wrist.switches() == switches, t
        assert c.wrist.leds() == leds, t

