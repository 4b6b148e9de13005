"""The wrist's two switches and two buttons with LEDs (thesis 2.3.1, Fig. 2.12).

The simulation has no hand on the wrist: :meth:`SimWrist.press` (buttons) and
:meth:`SimWrist.toggle` (switches) queue events as the operator (or a script) would; the
engine decides what they mean (switch 1 gravity compensation, switch 2 lock, button A mark,
button B air).
"""

from __future__ import annotations

from collections.abc import Callable

from engine.errors import BadInput
from engine.events import WRIST_INPUTS, WristEvent, WristInput


class SimWrist:
    """See :class:`engine.ports.WristInputs`.

    Parameters
    ----------
    now : callable
        The cell clock's ``now``.
    """

    def __init__(self, now: Callable[[], float]) -> None:
        self._now = now
        self._queue: list[WristEvent] = []
        self._leds: dict[WristInput, bool] = {k: False for k in WRIST_INPUTS}
        self._switches: dict[WristInput, bool] = {"switch1": False, "switch2": False}

    def poll(self) -> list[WristEvent]:
        """Events since the last poll, oldest first."""
        out, self._queue = self._queue, []
        return out

    def leds(self) -> dict[WristInput, bool]:
        """LED state per input."""
        return dict(self._leds)

    def set_led(self, which: WristInput, on: bool) -> None:
        """Switch one LED."""
        self._check(which)
        self._leds[which] = bool(on)

    def press(self, which: WristInput, *, source: str = "script", user: str = "") -> None:
        """Press a button (``button_a``/``button_b``) or flip a switch."""
        self._check(which)
        if which in self._switches:
            self.toggle(which, not self._switches[which], source=source, user=user)
            return
        self._queue.append(WristEvent(self._now(), which, True, source, user))

    def toggle(self, which: WristInput, value: bool, *, source: str = "script",
               user: str = "") -> None:
        """Set switch ``which`` to ``value``."""
        self._check(which)
        if which not in self._switches:
            raise BadInput(f"Expected a switch (switch1, switch2), got button {which!r}")
        self._switches[which] = bool(value)
        self._queue.append(WristEvent(self._now(), which, bool(value), source, user))

    @staticmethod
    def _check(which: str) -> None:
        if which not in WRIST_INPUTS:
            raise BadInput(f"Expected a wrist input in {list(WRIST_INPUTS)}, got {which!r}")
