"""The top line of every screen: the screens' keys and names (the active one highlighted) and
who controls the cell, sized for 80 columns."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, cast

from rich.text import Text
from textual import events
from textual.widgets import Static

if TYPE_CHECKING:
    from ..app import CellConsole

#: Screen titles by mode name, in the order of the function keys F1, F2, ...
SCREENS = {"teach": "Teach", "skills": "Skills", "sequences": "Sequences", "jobs": "Jobs",
           "cell": "Cell"}


def tabs_text(active: str, status: Sequence[str], width: int) -> tuple[Text, list[str]]:
    """The line: ``F1 Teach F2 Skills ...`` (the active tab highlighted), then the first of
    ``status`` that fits, right-aligned.

    Parameters
    ----------
    active : str
        Mode name of the screen shown.
    status : sequence of str
        What to say about the cell and its control, longest first; the last one is cut at its
        end when even it does not fit.
    width : int
        Columns of the line.

    Returns
    -------
    text : Text
        The line.
    columns : list of str
        Mode name under each column ("" elsewhere), for clicks.
    """
    text = Text(no_wrap=True, overflow="ellipsis")
    columns: list[str] = []
    if next(iter(SCREENS)) != active:
        text.append(" ")
        columns.append("")
    for i, (mode, name) in enumerate(SCREENS.items()):
        on = mode == active
        if on:
            label = f" F{i + 1} {name} "
            text.append(label, style="bold reverse")
        else:
            label = f"F{i + 1} {name} "
            text.append(f"F{i + 1}", style="bold")
            text.append(f" {name} ")
        columns.extend([mode] * len(label))
    rest = width - text.cell_len - 1
    if rest > 1 and status:
        shown = next((s for s in status if len(s) <= rest), status[-1])
        if len(shown) > rest:
            shown = shown[:rest - 1] + "…"
        text.append(" " * (rest - len(shown)) + shown + " ")
    return text, columns


class ScreenTabs(Static):
    """Tabs of the five screens (F1-F5; a click switches too) and the control status."""

    DEFAULT_CSS = """
    ScreenTabs { height: 1; width: 100%; background: $panel; color: $text; }
    """

    def __init__(self) -> None:
        super().__init__()
        self._columns: list[str] = []

    def on_mount(self) -> None:
        self.watch(self.app, "sub_title", self._changed)

    def _changed(self, _value: Any = None) -> None:
        self.refresh()

    @property
    def active(self) -> str:
        """Mode name of this widget's screen ("" when it is not one of the screens)."""
        for mode, screen_type in getattr(self.app, "MODES", {}).items():
            if isinstance(screen_type, type) and isinstance(self.screen, screen_type):
                return str(mode)
        return ""

    def render(self) -> Text:
        console = cast("CellConsole", self.app)
        text, self._columns = tabs_text(self.active, console.status_choices or
                                        (str(console.sub_title),), self.size.width)
        return text

    def on_click(self, event: events.Click) -> None:
        if 0 <= event.x < len(self._columns):
            self.app.switch_mode(self._columns[event.x])


__all__ = ["SCREENS", "ScreenTabs", "tabs_text"]
