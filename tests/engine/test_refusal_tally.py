"""engine.interlocks.RefusalTally: repeated identical refusals as few events (issue 16)."""

from __future__ import annotations

from typing import Any

import pytest

from engine.errors import InterlockError
from engine.interlocks import REFUSAL_WINDOW, RefusalTally, tallied_refusals


class Log:
    """An event sink that keeps (device, message, data)."""

    def __init__(self) -> None:
        self.events: list[tuple[str, str, dict[str, Any]]] = []

    def __call__(self, device: str, kind: str, message: str, level: str = "info",
                 **data: Any) -> None:
        assert kind == "interlock" and level == "warning"
        self.events.append((device, message, data))


def _refuse(tally: RefusalTally, log: Log, now: float, key: str = "H1 leg 3 leg_max",
            device: str = "H1", message: str = "refused") -> None:
    with pytest.raises(InterlockError), tallied_refusals(tally, log, now, key):
        raise InterlockError(f"{device}: {message}", device=device)


def _passes(tally: RefusalTally, log: Log, now: float) -> None:
    with tallied_refusals(tally, log, now, "H1 leg 3 leg_max"):
        pass


def test_repeats_within_the_window_are_one_count_reported_when_the_run_ends() -> None:
    tally, log = RefusalTally(), Log()
    for k in range(100):
        _refuse(tally, log, now=k * 0.01)            # 1 s of refusals at 100 Hz
    assert log.events == [("H1", "H1: refused", {})]
    _passes(tally, log, now=1.0)
    assert log.events[1:] == [("H1", "H1: refused (refused \u00d799)", {"count": 99})]
    _passes(tally, log, now=1.1)
    assert len(log.events) == 2


def test_a_long_run_is_one_event_per_window() -> None:
    tally, log = RefusalTally(), Log()
    n = 1000
    for k in range(n):                               # 10 windows at 50 Hz
        _refuse(tally, log, now=k * 10 * REFUSAL_WINDOW / n)
    _passes(tally, log, now=10 * REFUSAL_WINDOW)
    assert 10 <= len(log.events) <= 12
    assert 1 + sum(e[2].get("count", 0) for e in log.events) == n


def test_another_limit_or_a_pause_starts_a_new_run() -> None:
    tally, log = RefusalTally(), Log()
    _refuse(tally, log, 0.0)
    _refuse(tally, log, 0.1)
    _refuse(tally, log, 0.2, key="H1 leg 4 leg_min", message="leg 4")
    _refuse(tally, log, 0.2 + REFUSAL_WINDOW, key="H1 leg 4 leg_min", message="leg 4")
    _refuse(tally, log, 0.3 + REFUSAL_WINDOW, key="rail", device="rail", message="travel")
    assert [m for _, m, _ in log.events] == [
        "H1: refused", "H1: refused (refused \u00d71)", "H1: leg 4", "H1: leg 4", "rail: travel"]
