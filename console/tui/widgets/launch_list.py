"""The recent launches of runs, one line each, with what became of them and why.

A launch (:class:`engine.operations.runs_launch.LaunchStatus`) is ``HH:MM name outcome``:
``starting``, or the status of the run it started; a launch refused or failed at start says so
(``refused``, ``failed at start``). One launch's reason is given on the lines under its row,
cut to the box with an ellipsis (``cell busy: run R… by user U…``): the selected launch's
while the list has the focus (↑/↓ select), else the most recent one that failed (refused,
died, or a run that ended with an error). The full reasons are the box's tooltip, and Enter
(or a click on a row) shows the whole reason of that launch in a notification.
"""

from __future__ import annotations

import datetime as dt
import textwrap
from dataclasses import dataclass

from rich.text import Text
from textual import events
from textual.binding import Binding
from textual.reactive import reactive
from textual.widgets import Static

from engine.operations.runs_launch import LaunchStatus

from .text_fit import cut

#: Lines the reason of a launch may take under its row (the last one cut with "…").
REASON_LINES = 2
#: Columns a behaviour's name keeps on its row, at least (the outcome is cut first).
MIN_NAME = 8
#: Statuses of a launch that has not ended (its reason, if any, is not a failure yet).
GOING_ON = frozenset({"starting", "running"})


def launch_outcome(status: LaunchStatus) -> str:
    """What became of a launch, in words: ``refused: cell busy: ...``, ``failed at start:
    ...``, ``starting``, or the run's status (with its outcome when that says more)."""
    word = launch_word(status)
    return f"{word}: {status.reason}" if status.status in ("refused", "died") else word


def launch_word(status: LaunchStatus) -> str:
    """What became of a launch without its reason: ``refused``, ``failed at start``,
    ``starting``, or the run's status (with its outcome when that says more)."""
    if status.status == "refused":
        return "refused"
    if status.status == "died":
        return "failed at start"
    if status.status == "starting":
        return "starting"
    shown = status.outcome and status.outcome != status.status
    return status.status + (f" ({status.outcome})" if shown else "")


def launch_failure(status: LaunchStatus) -> str:
    """Why a launch failed ("" when it did not, or has not ended): the refusal, how its
    process died, or the error of the run it started."""
    return "" if status.status in GOING_ON else status.reason


def local_time(iso: str) -> str:
    """``HH:MM`` local time of a UTC ISO 8601 stamp (the stamp itself when it does not
    parse)."""
    try:
        return dt.datetime.fromisoformat(iso).astimezone().strftime("%H:%M")
    except ValueError:
        return iso


@dataclass(frozen=True)
class LaunchRow:
    """One line of the box: ``text``, and the index of the launch it belongs to."""

    index: int
    text: Text


def _cut_middle(text: str, width: int) -> str:
    """``text`` in ``width`` columns, its middle replaced by "…" (names of one family differ
    at their end: ``headlight_x07``, ``headlight_x82``)."""
    if len(text) <= width:
        return text
    tail = (width - 1) // 2
    return text[:width - 1 - tail] + "…" + (text[-tail:] if tail else "")


def reason_lines(reason: str, width: int | None, n_lines: int = REASON_LINES) -> list[str]:
    """``reason`` indented by two columns, wrapped to ``width`` on at most ``n_lines`` lines,
    the last ending in "…" when the reason is longer (one line, uncut, without a width)."""
    if width is None:
        return [f"  {reason}"]
    room = max(2, width - 2)
    lines = textwrap.wrap(reason, room, break_long_words=True, break_on_hyphens=False) or [""]
    if len(lines) > n_lines:
        lines = lines[:n_lines]
        last = lines[-1]
        lines[-1] = last[:room - 1] + "…" if len(last) >= room else last + "…"
    return [f"  {s}" for s in lines]


def row_word(status: LaunchStatus) -> str:
    """:func:`launch_word` as short as a row of the box needs (``died`` for ``failed at
    start``)."""
    return "died" if status.status == "died" else launch_word(status)


def explained(launches: list[LaunchStatus], selected: str = "") -> int | None:
    """Index of the launch whose reason the box gives: the ``selected`` launch (id) when it
    is listed, else the most recent one that failed (None: none)."""
    ids = [s.launch for s in launches]
    if selected and selected in ids:
        index = ids.index(selected)
        return index if launch_failure(launches[index]) else None
    return next((i for i, s in enumerate(launches) if launch_failure(s)), None)


def launch_rows(launches: list[LaunchStatus], width: int | None = None,
                height: int | None = None, selected: str = "") -> list[LaunchRow]:
    """The lines of the box, newest launch first: one per launch, and the reason of the
    launch :func:`explained` under its row; at most ``height`` lines of at most ``width``
    columns (None: unbounded). When they do not all fit, the oldest launches go first, then
    those between the newest and the explained one; the explained launch and its reason
    stay."""
    chosen = explained(launches, selected)
    reason: list[str] = []
    if chosen is not None:
        # the lines no other launch needs, at least REASON_LINES (less in a very low box)
        room = REASON_LINES if height is None else \
            max(1, min(height - 1, max(REASON_LINES, height - len(launches))))
        reason = reason_lines(launch_failure(launches[chosen]), width, room)
    order = list(range(len(launches)))
    if height is not None:
        n_rows = max(1, height - len(reason))
        if chosen is None or chosen < n_rows:
            order = order[:n_rows]
        else:
            order = [*order[:n_rows - 1], chosen]
    rows: list[LaunchRow] = []
    for i in order:
        status = launches[i]
        mark = "▸" if selected and status.launch == selected else ""
        failed = bool(launch_failure(status)) or status.ended_at_start
        head = f"{mark}{local_time(status.created)} "
        word = f" {row_word(status)}"
        name = status.behaviour
        if width is not None:
            name = _cut_middle(name, max(MIN_NAME, width - len(head) - len(word)))
            word = cut(word, max(0, width - len(head) - len(name)))
        line = Text(style="reverse" if mark else "")
        line.append(head)
        line.append(name, style="bold")
        line.append(word, style="red" if failed else "")
        rows.append(LaunchRow(i, line))
        if i == chosen:
            rows.extend(LaunchRow(i, Text(s, style="red")) for s in reason)
    return rows


def launches_text(launches: list[LaunchStatus], width: int | None = None,
                  height: int | None = None, selected: str = "") -> Text:
    """The box's text (see :func:`launch_rows`)."""
    if not launches:
        return Text("none yet (s starts a run)", style="grey62")
    return Text("\n").join(row.text for row in launch_rows(launches, width, height, selected))


def full_reasons(launches: list[LaunchStatus]) -> str:
    """Every failed launch listed with its whole reason, one paragraph each ("" when none
    failed): the box's tooltip."""
    return "\n\n".join(f"{local_time(s.created)} {s.behaviour} {launch_word(s)}: "
                       f"{launch_failure(s)}" for s in launches if launch_failure(s))


class LaunchList(Static, can_focus=True):
    """Set ``launches`` (newest first); ↑/↓ select one while focused, Enter tells its whole
    outcome."""

    DEFAULT_CSS = """
    LaunchList { border: round $secondary; height: 6; padding: 0 1; }
    LaunchList:focus { border: round $accent; }
    """

    BINDINGS = [
        Binding("up", "move(-1)", "Newer", show=False),
        Binding("down", "move(1)", "Older", show=False),
        # not in the footer (it is full at 80 columns): the box's subtitle names the key
        Binding("enter", "tell", "Why", show=False,
                tooltip="The whole outcome of the selected launch"),
    ]

    launches: reactive[list[LaunchStatus]] = reactive(list, always_update=True)
    #: Id of the launch selected ("" while the list has not the focus).
    selected: reactive[str] = reactive("")

    def on_mount(self) -> None:
        self.border_title = "Launches"

    def watch_launches(self, launches: list[LaunchStatus]) -> None:
        reasons = full_reasons(launches)
        self.tooltip = Text(reasons) if reasons else None
        if self.selected and self.selected not in {s.launch for s in launches}:
            self.selected = launches[0].launch if launches else ""

    def on_focus(self) -> None:
        if not self.selected and self.launches:
            index = explained(self.launches)
            self.selected = self.launches[index or 0].launch
        self.border_subtitle = "↑↓ ⏎ why"

    def on_blur(self) -> None:
        self.selected = ""
        self.border_subtitle = ""

    def action_move(self, step: int) -> None:
        """Select the next newer (``step`` -1) or older (1) launch."""
        ids = [s.launch for s in self.launches]
        if not ids:
            return
        at = ids.index(self.selected) if self.selected in ids else 0
        self.selected = ids[min(len(ids) - 1, max(0, at + step))]

    def action_tell(self) -> None:
        """The whole outcome of the selected launch (else the one explained), in a
        notification."""
        index = explained(self.launches, self.selected)
        if index is None:
            index = next((i for i, s in enumerate(self.launches)
                          if s.launch == self.selected), None)
        if index is None:
            return
        self._tell(self.launches[index])

    def _tell(self, status: LaunchStatus) -> None:
        failure = launch_failure(status)
        self.notify(f"{status.behaviour} {launch_word(status)}" +
                    (f": {failure}" if failure else "") + f" (launch {status.launch})",
                    title=f"Launch at {local_time(status.created)}",
                    severity="error" if failure else "information", timeout=20, markup=False)

    def on_click(self, event: events.Click) -> None:
        """A click on a row selects its launch and tells its whole outcome."""
        rows = self._rows()
        y = event.y - self.gutter.top
        if 0 <= y < len(rows) and self.launches:
            status = self.launches[rows[y].index]
            self.selected = status.launch if self.has_focus else ""
            self._tell(status)

    def _rows(self) -> list[LaunchRow]:
        size = self.content_size
        return launch_rows(self.launches, size.width or None, size.height or None,
                           self.selected)

    def render(self) -> Text:
        size = self.content_size
        return launches_text(self.launches, size.width or None, size.height or None,
                             self.selected)

    @property
    def text(self) -> str:
        """What the list shows, as plain text."""
        return self.render().plain


__all__ = ["GOING_ON", "LaunchList", "LaunchRow", "REASON_LINES", "explained", "full_reasons",
           "launch_failure", "launch_outcome", "launch_rows", "launch_word", "launches_text",
           "local_time", "reason_lines", "row_word"]
