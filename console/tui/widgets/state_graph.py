"""The state machine of a behaviour as text, the current state highlighted.

One line per state: ``▶ name  type  outcome→next …``; states of sub-behaviours are shown
under their parent indented (dotted paths, as the executor names them).
"""

from __future__ import annotations

from typing import Any

from rich.text import Text
from textual.reactive import reactive
from textual.widgets import Static


def graph_lines(tree: Any, prefix: str = "", depth: int = 0) -> list[tuple[str, str]]:
    """``(path, label)`` per state of ``tree`` (an :class:`engine.behaviours.schema.Behaviour`),
    sub-behaviours expanded in place."""
    out: list[tuple[str, str]] = []
    for name, spec in tree.states.items():
        path = f"{prefix}{name}"
        arrows = " ".join(f"{o}→{t}" for o, t in spec.transitions.items())
        kind = f"[{spec.behaviour}]" if spec.type == "behaviour" else spec.type
        out.append((path, f"{'  ' * depth}{name} {kind}  {arrows}"))
        if spec.type == "behaviour" and spec.behaviour in tree.subs:
            out.extend(graph_lines(tree.subs[spec.behaviour], f"{path}.", depth + 1))
    return out


class StateGraph(Static):
    """Set ``tree`` (a loaded behaviour) and ``current`` (dotted state path)."""

    DEFAULT_CSS = """
    StateGraph { border: round $secondary; height: 1fr; padding: 0 1; overflow-y: auto;
                 text-wrap: nowrap; text-overflow: ellipsis; }
    """

    tree: reactive[Any] = reactive(None, always_update=True)
    current: reactive[str] = reactive("")
    outcome: reactive[str] = reactive("")

    def on_mount(self) -> None:
        self.border_title = "State machine"

    def render(self) -> Text:
        if self.tree is None:
            return Text("select a behaviour", style="italic")
        text = Text(no_wrap=True, overflow="ellipsis")
        for i, (path, label) in enumerate(graph_lines(self.tree)):
            active = bool(self.current) and (self.current == path or
                                             self.current.startswith(path + "."))
            if i:
                text.append("\n")
            text.append("▶ " if active else "  ", style="bold green")
            text.append(label, style="bold black on green" if active else "")
        if self.outcome:
            text.append(f"\n■ outcome: {self.outcome}", style="bold")
        return text
