"""The state machine of a behaviour as text, the current state highlighted.

One entry per state: ``▶ name  type`` and its transitions ``outcome→next``; the transitions
follow on the same line when the whole fits the panel, else on continuation lines indented
under the state, wrapped between transitions (so no target is cut off at 80 columns). States
of sub-behaviours are shown under their parent, indented (dotted paths, as the executor names
them). The panel scrolls, and keeps the current state in view.
"""

from __future__ import annotations

import textwrap
from dataclasses import dataclass
from typing import Any

from rich.text import Text
from textual.app import ComposeResult
from textual.containers import VerticalScroll
from textual.geometry import Size
from textual.reactive import reactive
from textual.widgets import Static

from .text_fit import cut

#: Columns the transitions of a state are indented by, under its name.
CONTINUATION_INDENT = 4
#: Style of the current state's lines.
ACTIVE_STYLE = "bold black on green"


@dataclass(frozen=True)
class GraphEntry:
    """One state as listed: its dotted ``path``, nesting ``depth``, ``name``, ``kind`` (the
    state type, ``[sub]`` for an included behaviour) and ``arrows`` (``outcome→next`` each)."""

    path: str
    depth: int
    name: str
    kind: str
    arrows: tuple[str, ...]


def graph_entries(tree: Any, prefix: str = "", depth: int = 0) -> list[GraphEntry]:
    """The states of ``tree`` (an :class:`engine.behaviours.schema.Behaviour`) in file order,
    sub-behaviours expanded in place under the state that includes them."""
    out: list[GraphEntry] = []
    for name, spec in tree.states.items():
        path = f"{prefix}{name}"
        kind = f"[{spec.behaviour}]" if spec.type == "behaviour" else str(spec.type)
        arrows = tuple(f"{o}→{t}" for o, t in spec.transitions.items())
        out.append(GraphEntry(path, depth, str(name), kind, arrows))
        if spec.type == "behaviour" and spec.behaviour in tree.subs:
            out.extend(graph_entries(tree.subs[spec.behaviour], f"{path}.", depth + 1))
    return out


def entry_lines(entry: GraphEntry, width: int) -> list[str]:
    """The lines of one state at ``width`` columns, the two-column marker (``▶ ``) excluded:
    ``name kind  arrows`` when that fits, else ``name kind`` and the arrows on continuation
    lines indented by :data:`CONTINUATION_INDENT` under the name, wrapped between arrows (the
    kind starts the continuation when even ``name kind`` is too wide; an arrow wider than a
    whole line is wrapped inside it)."""
    indent = "  " * entry.depth
    head = f"{indent}{entry.name} {entry.kind}"
    one = f"{head}  {' '.join(entry.arrows)}" if entry.arrows else head
    if len(one) <= width:
        return [one]
    rest = list(entry.arrows)
    if len(head) > width:
        head, rest = f"{indent}{entry.name}", [entry.kind, *rest]
    lead = indent + " " * CONTINUATION_INDENT
    room = max(1, width - len(lead))
    body = textwrap.wrap(" ".join(rest), room, break_long_words=True, break_on_hyphens=False)
    return [cut(head, width), *(lead + line for line in body)]


def graph_text(tree: Any, current: str = "", width: int = 80, outcome: str = "") -> Text:
    """The state machine at ``width`` columns (the marker included), the current state
    highlighted (``current``: dotted path; a state is current when it or a state inside it
    is), and the run's ``outcome`` on the last line when it ended.

    Parameters
    ----------
    tree : Behaviour or None
        The loaded behaviour (None: nothing selected).
    current : str
        Dotted path of the active state ("" when no run is active).
    width : int
        Columns available; no line is wider.
    outcome : str
        Outcome of the run shown ("" while it goes on, or without a run).
    """
    if tree is None:
        return Text("select a behaviour", style="italic")
    width = max(4, width)
    text = Text(no_wrap=True, overflow="ellipsis")
    first = True
    for entry in graph_entries(tree):
        active = bool(current) and (current == entry.path or
                                    current.startswith(entry.path + "."))
        for i, line in enumerate(entry_lines(entry, width - 2)):
            if not first:
                text.append("\n")
            first = False
            text.append("▶ " if active and i == 0 else "  ", style="bold green")
            text.append(line, style=ACTIVE_STYLE if active else "")
    if outcome:
        text.append("\n" + cut(f"■ outcome: {outcome}", width), style="bold")
    return text


def current_line(tree: Any, current: str, width: int) -> int | None:
    """Index of the first line of the innermost state listed that ``current`` is in (None
    when no state is current)."""
    if tree is None or not current:
        return None
    row, found = 0, None
    for entry in graph_entries(tree):
        if current == entry.path or current.startswith(entry.path + "."):
            found = row
        row += len(entry_lines(entry, max(4, width) - 2))
    return found


class GraphBody(Static):
    """The text of the state machine, as wide as the panel and as tall as its lines."""

    DEFAULT_CSS = """
    GraphBody { width: 1fr; height: auto; }
    """

    def __init__(self, graph: StateGraph) -> None:
        super().__init__()
        self.graph = graph

    def _text(self, width: int) -> Text:
        g = self.graph
        return graph_text(g.tree, g.current, width, g.outcome)

    def get_content_height(self, container: Size, viewport: Size, width: int) -> int:
        return len(self._text(width).plain.split("\n"))

    def render(self) -> Text:
        return self._text(self.content_size.width or 80)


class StateGraph(VerticalScroll):
    """Set ``tree`` (a loaded behaviour), ``current`` (dotted state path) and ``outcome``."""

    DEFAULT_CSS = """
    StateGraph { border: round $secondary; height: 1fr; padding: 0 1; }
    """

    tree: reactive[Any] = reactive(None, always_update=True)
    current: reactive[str] = reactive("")
    outcome: reactive[str] = reactive("")

    def compose(self) -> ComposeResult:
        yield GraphBody(self)

    def on_mount(self) -> None:
        self.border_title = "State machine"

    def _changed(self) -> None:
        if self.is_mounted:
            for body in self.query(GraphBody):
                body.refresh(layout=True)

    def watch_tree(self, old: Any, new: Any) -> None:
        """Re-draw; another behaviour (not the same one re-read) is shown from its top."""
        self._changed()
        other = (old is None) != (new is None) or (
            old is not None and new is not None and old.name != new.name)
        if other and self.is_mounted and not self.current:
            self.scroll_home(animate=False)

    def watch_current(self) -> None:
        """Re-draw, and scroll the new current state into view (only when it changes, so
        the operator may scroll away while the run stays in one state)."""
        self._changed()
        if self.is_mounted:
            self.call_after_refresh(self._follow_current)

    def watch_outcome(self) -> None:
        self._changed()

    def _follow_current(self) -> None:
        """Scroll so that the current state's first line is in view."""
        row = current_line(self.tree, self.current, self.scrollable_content_region.width)
        if row is None:
            return
        height = self.scrollable_content_region.height
        if not self.scroll_y <= row < self.scroll_y + height:
            self.scroll_to(y=max(0, row - 1), animate=False)

    @property
    def text(self) -> str:
        """What the panel holds (every line, scrolled into view or not), as plain text."""
        width = self.scrollable_content_region.width or 80
        return graph_text(self.tree, self.current, width, self.outcome).plain


__all__ = ["CONTINUATION_INDENT", "GraphBody", "GraphEntry", "StateGraph", "current_line",
           "entry_lines", "graph_entries", "graph_text"]
