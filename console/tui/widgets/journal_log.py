"""A scrolling log of presses, device events or a run's journal."""

from __future__ import annotations

from rich.markup import escape
from textual.widgets import RichLog


def device_text(device: str, message: str) -> str:
    """``device: message`` for a log line, escaped for Rich markup; a message that already names
    its device (the simulated cell's do: ``tool changer: opened``) is shown as it is."""
    named = message.lower().startswith((f"{device.lower()}:",
                                        f"{device.replace('_', ' ').lower()}:"))
    return escape(message if named else f"{device}: {message}")


class JournalLog(RichLog):
    """Append-only log lines with markup; keeps the last ``max_lines``."""

    DEFAULT_CSS = """
    JournalLog { border: round $secondary; height: 1fr; }
    """

    def __init__(self, title: str = "Log", **kwargs: object) -> None:
        super().__init__(max_lines=500, markup=True, wrap=True, **kwargs)  # type: ignore[arg-type]
        self._title = title
        self.lines_written: list[str] = []

    def on_mount(self) -> None:
        self.border_title = self._title

    def add(self, line: str) -> None:
        """Append one line (Rich markup allowed)."""
        self.lines_written.append(line)
        del self.lines_written[:-500]
        self.write(line)
