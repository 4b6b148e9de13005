"""A scrolling log of presses, device events or a run's journal."""

from __future__ import annotations

from rich.markup import escape
from textual import events
from textual.widgets import RichLog


def device_text(device: str, message: str) -> str:
    """``device: message`` for a log line, escaped for Rich markup; a message that already names
    its device (the simulated cell's do: ``tool changer: opened``) is shown as it is."""
    named = message.lower().startswith((f"{device.lower()}:",
                                        f"{device.replace('_', ' ').lower()}:"))
    return escape(message if named else f"{device}: {message}")


class JournalLog(RichLog):
    """Append-only log lines with markup; keeps the last ``max_lines``.

    RichLog wraps a line once, at the width it has when the line is written, and crops it
    later; this log wraps its lines again whenever its width changes, so a line written while
    the box was hidden or narrower reads whole.
    """

    DEFAULT_CSS = """
    JournalLog { border: round $secondary; height: 1fr; }
    """

    def __init__(self, title: str = "Log", **kwargs: object) -> None:
        # min_width=1: RichLog renders every line at least 78 wide (its default) and crops it
        # in a narrower box; the journal boxes are 26 to 48 columns at 80x24
        super().__init__(max_lines=500, markup=True, wrap=True, min_width=1,
                         **kwargs)  # type: ignore[arg-type]
        self._title = title
        self.lines_written: list[str] = []

    def on_mount(self) -> None:
        self.border_title = self._title
        self._wrapped_at = 0

    def on_resize(self, event: events.Resize) -> None:
        width = self.scrollable_content_region.width
        if width and width != self._wrapped_at and self.lines_written:
            self._wrapped_at = width
            self.clear()
            for line in self.lines_written:
                self.write(line)

    def add(self, line: str) -> None:
        """Append one line (Rich markup allowed)."""
        self.lines_written.append(line)
        del self.lines_written[:-500]
        self._wrapped_at = self.scrollable_content_region.width
        self.write(line)
