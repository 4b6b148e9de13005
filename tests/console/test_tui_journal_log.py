"""The journal box wraps its lines at its own width, also lines written while it was hidden."""

from __future__ import annotations

from _tui_helpers import run
from textual.app import App, ComposeResult

from console.tui.widgets.journal_log import JournalLog

LONG = ("launch L1 of headlight_x07 refused: cell busy: run R20261220-071500-abcd by root on vm "
        "holds the cell; wait for it or `cell runs abort R20261220-071500-abcd`")


class _LogApp(App[None]):
    def compose(self) -> ComposeResult:
        yield JournalLog("Journal", id="log")


def _shown(log: JournalLog) -> str:
    return "\n".join(strip.text for strip in log.lines)


def test_a_line_written_while_hidden_reads_whole_once_shown() -> None:
    app = _LogApp()

    async def go() -> None:
        async with app.run_test(size=(50, 12)) as pilot:
            log = app.query_one(JournalLog)
            log.display = False
            await pilot.pause()
            log.add(LONG)
            log.display = True
            await pilot.pause(0.2)
            width = log.scrollable_content_region.width
            shown = _shown(log)
            assert all(len(line.rstrip()) <= width for line in shown.splitlines()), shown
            assert " ".join(shown.split()) == LONG
            await pilot.resize_terminal(70, 12)
            await pilot.pause(0.2)
            assert " ".join(_shown(log).split()) == LONG
            assert len(_shown(log).splitlines()) < len(shown.splitlines())   # wrapped wider

    run(go())
