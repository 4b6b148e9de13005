"""The wrist panel: two switches and two buttons with their LEDs (thesis 2.3.1, Fig. 2.12)."""

from __future__ import annotations

from rich.text import Text
from textual.reactive import reactive
from textual.widgets import Static

#: (input, key, label, colour of the lit LED)
_ROWS = (("switch1", "1", "switch 1  gravity comp", "bright_green"),
         ("switch2", "2", "switch 2  tool lock", "bright_green"),
         ("button_a", "a", "button A  mark", "dodger_blue1"),
         ("button_b", "b", "button B  air", "green3"))


class WristPanel(Static):
    """Mirror of the wrist inputs; ``leds`` is set from the cell snapshot (attributes down)."""

    DEFAULT_CSS = """
    WristPanel { border: round $secondary; height: 6; padding: 0 1; }
    """

    leds: reactive[dict[str, bool]] = reactive(dict, always_update=True)
    flash: reactive[str] = reactive("")
    #: Teach mode of a reconfiguration program: button A records the program's poses and
    #: button B is on key ``B`` (``b`` is the brake key).
    teach_mode: reactive[bool] = reactive(False)

    def on_mount(self) -> None:
        self.border_title = "Wrist"

    def render(self) -> Text:
        text = Text()
        for i, (name, key, label, colour) in enumerate(_ROWS):
            on = self.leds.get(name, False) or self.flash == name
            if self.teach_mode and name == "button_a":
                label = "button A  record pose"
            elif self.teach_mode and name == "button_b":
                key = "B"                     # b is the brake key in teach mode
            text.append(f"[{key}] ", style="bold")
            text.append("● " if on else "○ ", style=colour if on else "grey50")
            text.append(label, style="bold" if on else "")
            if i < len(_ROWS) - 1:
                text.append("\n")
        return text
