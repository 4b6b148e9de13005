"""The recent launches of runs, one line each, with what became of them.

A launch (:class:`engine.operations.runs_launch.LaunchStatus`) is ``HH:MM name outcome``:
``starting``, or the status of the run it started; a launch refused or failed at start
(``refused``, ``failed at start``) gives its reason on the lines below, wrapped, so the
operator reads why (``cell busy: run R by user U since T``) without opening a log.
"""

from __future__ import annotations

import datetime as dt

from rich.text import Text
from textual.reactive import reactive
from textual.widgets import Static

from engine.operations.runs_launch import LaunchStatus


def launch_outcome(status: LaunchStatus) -> str:
    """What became of a launch, in words: ``refused: cell busy: ...``, ``failed at start:
    ...``, ``starting``, or the run's status (with its outcome when that says more)."""
    if status.status == "refused":
        return f"refused: {status.reason}"
    if status.status == "died":
        return f"failed at start: {status.reason}"
    if status.status == "starting":
        return "starting"
    shown = status.outcome and status.outcome != status.status
    return status.status + (f" ({status.outcome})" if shown else "")


def local_time(iso: str) -> str:
    """``HH:MM`` local time of a UTC ISO 8601 stamp (the stamp itself when it does not
    parse)."""
    try:
        return dt.datetime.fromisoformat(iso).astimezone().strftime("%H:%M")
    except ValueError:
        return iso


def launches_text(launches: list[LaunchStatus]) -> Text:
    """One line per launch, newest first; a launch refused or failed at start says so on its
    line and gives its reason, wrapped, below it."""
    if not launches:
        return Text("none yet (s starts a run)", style="grey62")
    out = Text()
    for i, status in enumerate(launches):
        if i:
            out.append("\n")
        out.append(f"{local_time(status.created)} ")
        out.append(status.behaviour, style="bold")
        if status.ended_at_start:
            word = "refused" if status.status == "refused" else "failed at start"
            out.append(f" {word}\n", style="red")
            out.append(f"  {status.reason}", style="red")
        else:
            out.append(f" {launch_outcome(status)}")
    return out


class LaunchList(Static):
    """Set ``launches`` (newest first)."""

    DEFAULT_CSS = """
    LaunchList { border: round $secondary; height: 6; padding: 0 1; }
    """

    launches: reactive[list[LaunchStatus]] = reactive(list, always_update=True)

    def on_mount(self) -> None:
        self.border_title = "Launches"

    def render(self) -> Text:
        return launches_text(self.launches)

    @property
    def text(self) -> str:
        """What the list shows, as plain text."""
        return launches_text(self.launches).plain


__all__ = ["LaunchList", "launch_outcome", "launches_text", "local_time"]
