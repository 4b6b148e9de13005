"""A skill's version history; Enter picks a version to restore."""

from __future__ import annotations

from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.screen import ModalScreen
from textual.widgets import DataTable, Label

from engine.store import SkillInfo


class HistoryDialog(ModalScreen[int | None]):
    """Versions of one skill (current first); dismisses with the version to restore or None."""

    DEFAULT_CSS = """
    HistoryDialog { align: center middle; }
    HistoryDialog > Vertical { width: 76; max-width: 98%; height: 80%; border: thick $accent;
                               background: $surface; padding: 0 1; }
    HistoryDialog DataTable { height: 1fr; }
    """
    BINDINGS = [Binding("escape", "cancel", "Close"), Binding("enter", "pick", "Restore")]

    def __init__(self, name: str, current: SkillInfo, history: list[SkillInfo]) -> None:
        super().__init__()
        self.skill_name = name
        self._rows = [current, *reversed(history)]

    def compose(self) -> ComposeResult:
        with Vertical():
            yield Label(f"History of {self.skill_name} (Enter restore · Esc close)")
            yield DataTable(cursor_type="row")

    def on_mount(self) -> None:
        table = self.query_one(DataTable)
        table.add_columns("v", "kind", "by", "at", "note")
        for i, info in enumerate(self._rows):
            note = "current" if i == 0 else (f"restored v{info.restored_from}"
                                             if info.restored_from else "")
            table.add_row(str(info.version), info.kind, info.written_by,
                          info.written_at[:19].replace("T", " "), note, key=str(info.version))
        table.focus()

    def on_data_table_row_selected(self, event: DataTable.RowSelected) -> None:
        self.action_pick()

    def action_pick(self) -> None:
        table = self.query_one(DataTable)
        row = table.cursor_row
        if row <= 0:
            self.notify("that is the current version", severity="warning")
            return
        self.dismiss(self._rows[row].version)

    def action_cancel(self) -> None:
        self.dismiss(None)
