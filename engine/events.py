"""Events that devices and the runtime publish (frozen dataclasses, JSON-friendly).

Devices append :class:`DeviceEvent` records as they act (brake released, latch closed,
protective stop, fault); the executor drains them into the run journal. Wrist inputs arrive as
:class:`WristEvent`.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, Literal

#: The four inputs on the robot's wrist (thesis 2.3.1, Fig. 2.12).
WristInput = Literal["switch1", "switch2", "button_a", "button_b"]
WRIST_INPUTS: tuple[WristInput, ...] = ("switch1", "switch2", "button_a", "button_b")

#: Severity of a device event.
Level = Literal["info", "warning", "error"]


@dataclass(frozen=True)
class DeviceEvent:
    """Something a device did or refused.

    Parameters
    ----------
    time : float
        Cell clock time [s].
    device : str
        Device name (``arm``, ``tool_changer``, ``rail``, ``table``, ``H1``, ...).
    kind : str
        Short machine-readable tag (``brakes_released``, ``latched``, ``protective_stop``,
        ``interlock``, ``fault``, ...).
    message : str
        One line for the operator.
    level : {"info", "warning", "error"}
    data : dict
        JSON-serialisable details (margins, values, limits).
    """

    time: float
    device: str
    kind: str
    message: str
    level: Level = "info"
    data: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form for journals and ``--json`` output."""
        return asdict(self)


@dataclass(frozen=True)
class WristEvent:
    """A press or toggle of one of the wrist inputs.

    Parameters
    ----------
    time : float
        Cell clock time [s].
    input : {"switch1", "switch2", "button_a", "button_b"}
    value : bool
        New switch position, or True for a button press.
    source : str
        ``wrist`` for the real inputs, ``keyboard`` for the console's keys, ``script``.
    user : str
        Who pressed it (OS user for the console; empty for the hardware).
    """

    time: float
    input: WristInput
    value: bool
    source: str = "wrist"
    user: str = ""

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form for journals."""
        return asdict(self)
