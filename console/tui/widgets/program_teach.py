"""The teach mode's panel: the six steps of teaching a reconfiguration program (thesis 3.2),
the current one highlighted with its instruction, and what button A recorded."""

from __future__ import annotations

from dataclasses import dataclass

from rich.text import Text
from textual.reactive import reactive
from textual.widgets import Static

from engine.operations.teach_program import STEP_KEYS

#: What each step is, shown for the steps that are not the current one (the current one shows
#: the title the engine gives it, e.g. "latch onto H1").
STEP_LABELS: dict[str, str] = {
    "latch": "latch onto the part (2)",
    "record_initial": "record initial pose (a)",
    "release": "release the brakes (b)",
    "guide_part": "guide the part, engage (b)",
    "record_final": "record final pose (a)",
    "finish": "save the program (s)",
}


@dataclass(frozen=True)
class ProgramView:
    """What the panel shows of one teaching (read on the cell driver's thread).

    Attributes
    ----------
    part : str
        The passive part taught (``rail``, ``table`` or a hexapod's name).
    step : str
        The current step, one of :data:`~engine.operations.teach_program.STEP_KEYS`.
    title, instruction : str
        The current step's title and what to do now.
    can_save : bool
        Both poses are recorded and the part moved between them.
    initial, final : str
        The recorded poses in words ("-" before recording).
    """

    part: str
    step: str
    title: str
    instruction: str
    can_save: bool
    initial: str = "-"
    final: str = "-"


class ProgramPanel(Static):
    """Shows a :class:`ProgramView` (set ``view``; None shows how to choose a part)."""

    DEFAULT_CSS = """
    ProgramPanel { border: round $accent; padding: 0 1; height: 1fr; }
    """

    view: reactive[ProgramView | None] = reactive(None, always_update=True)

    def on_mount(self) -> None:
        self.border_title = "Teach program"

    def watch_view(self, view: ProgramView | None) -> None:
        self.border_title = "Teach program" if view is None else f"Teach program · {view.part}"

    def render(self) -> Text:
        v = self.view
        if v is None:
            return Text("reading the cell ...", style="italic")
        text = Text()
        current = STEP_KEYS.index(v.step)
        recorded = {"record_initial": v.initial != "-", "record_final": v.final != "-"}
        for i, key in enumerate(STEP_KEYS):
            if i == current:
                text.append(f"▶ {i + 1} {v.title}", style="bold reverse")
            else:
                done = i < current or recorded.get(key, False)
                text.append("✓ " if done else "  ", style="green")
                text.append(f"{i + 1} {STEP_LABELS[key]}", style="" if done else "grey62")
            text.append("\n")
        text.append(v.instruction, style="bold yellow")
        text.append("\ninitial ", style="bold")
        text.append(v.initial)
        text.append("\nfinal   ", style="bold")
        text.append(v.final)
        text.append("\ns save · e run · x discard", style="grey62")
        return text
