"""Messages of the console app (posted from the cell driver thread and by widgets).

High-rate telemetry (:class:`CellTick`) implements ``can_replace`` so that the message queue
coalesces ticks the UI had no time to show (the toolong habit); ticks that carry wrist or device
events are never dropped.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from textual.message import Message

from engine.events import DeviceEvent, WristEvent

from .cell_driver import CellSnapshot


@dataclass
class CellTick(Message, bubble=False):
    """A new snapshot of the cell, with the wrist and device events since the last tick."""

    snapshot: CellSnapshot
    wrist: list[WristEvent]
    events: list[DeviceEvent]

    def can_replace(self, message: Message) -> bool:
        """Replace an older queued tick that carried no events (it only had telemetry)."""
        return isinstance(message, CellTick) and not message.wrist and not message.events


@dataclass
class ControlChanged(Message):
    """This console gained or lost control of the cell."""

    in_control: bool
    holder: str


@dataclass
class CellResult(Message, bubble=False):
    """A command submitted to the cell driver finished: ``result`` or ``error``."""

    callback: object
    result: object
    error: BaseException | None


@dataclass
class StoreChanged(Message, bubble=False):
    """The store changed (in any process): ``stamp`` is its new change stamp (pushed by the
    cell server, or read by the console's own watcher when no server pushes)."""

    stamp: Any

    def can_replace(self, message: Message) -> bool:
        """A newer stamp replaces an older one still queued (views re-read the store anyway)."""
        return isinstance(message, StoreChanged)
