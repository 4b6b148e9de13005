"""The wrist's two switches and two buttons with LEDs (thesis 2.3.1, Fig. 2.12).

The simulation has no hand on the wrist: :meth:`SimWrist.press` (buttons, or a flip of a
switch) and :meth:`SimWrist.toggle` (a switch to a position) queue events as the operator (or a
script) would; the engine decides what they mean (switch 1 gravity compensation, switch 2 lock,
button A mark, button B air). The model is :class:`engine.events.WristEventQueue`, shared with
the fake cell so that both twins answer the same presses with the same events.
"""

from __future__ import annotations

from engine.events import WristEventQueue


class SimWrist(WristEventQueue):
    """See :class:`engine.ports.WristInputs` and :class:`engine.events.WristEventQueue`.

    Parameters
    ----------
    now : callable
        The cell clock's ``now`` [s].
    """
