"""A skill's version history; Enter picks a version to restore.

Given the store, the dialog follows it (:class:`console.tui.app.StoreView`): a version written,
restored or deleted elsewhere while it is open shows at once.
"""

from __future__ import annotations

from textual import work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.screen import ModalScreen
from textual.widgets import DataTable, Label

from engine.errors import EngineError, NotFound
from engine.store import SkillInfo, SkillStore

from ..store_watch import Coalesce


class HistoryDialog(ModalScreen[int | None]):
    """Versions of one skill (current first); dismisses with the version to restore or None."""

    DEFAULT_CSS = """
    HistoryDialog { align: center middle; }
    HistoryDialog > Vertical { width: 76; max-width: 98%; height: 80%; border: thick $accent;
                               background: $surface; padding: 0 1; }
    HistoryDialog DataTable { height: 1fr; }
    """
    BINDINGS = [Binding("escape", "cancel", "Close"), Binding("enter", "pick", "Restore")]

    def __init__(self, name: str, current: SkillInfo, history: list[SkillInfo], *,
                 store: SkillStore | None = None) -> None:
        super().__init__()
        self.skill_name = name
        self.store = store
        self._rows = [current, *reversed(history)]
        self._reload = Coalesce(self.reload)
        self.gone = ""

    def compose(self) -> ComposeResult:
        with Vertical():
            yield Label(self._title(), id="history-title")
            yield DataTable(cursor_type="row")

    def _title(self) -> str:
        if self.gone:
            return f"{self.skill_name}: {self.gone} (Esc close)"
        return f"History of {self.skill_name} (Enter restore · Esc close)"

    def on_mount(self) -> None:
        table = self.query_one(DataTable)
        table.add_columns("v", "kind", "by", "at", "note")
        self._fill()
        table.focus()

    def _fill(self) -> None:
        table = self.query_one(DataTable)
        row = table.cursor_row
        table.clear()
        for i, info in enumerate(self._rows):
            restored = f"restored v{info.restored_from}" if info.restored_from else ""
            note = ("current" + (f", {restored}" if restored else "")) if i == 0 else restored
            table.add_row(str(info.version), info.kind, info.written_by,
                          info.written_at[:19].replace("T", " "), note, key=str(info.version))
        if self._rows:
            table.move_cursor(row=min(max(row, 0), len(self._rows) - 1))

    # -- following the store ------------------------------------------------------------------
    def on_store_change(self, stamp: object) -> None:
        if self.store is not None:
            self._reload.request()

    @work(thread=True, group="history-load", exit_on_error=False)
    def reload(self) -> None:
        """Read the skill's versions again (off the UI thread)."""
        store = self.store
        rows: list[SkillInfo] = []
        gone = ""
        try:
            try:
                if store is not None:
                    rows = [store.info(self.skill_name),
                            *reversed(store.history(self.skill_name))]
            except NotFound:
                gone = "deleted (moved to the trash) elsewhere"
            except EngineError as exc:
                gone = f"cannot read its history ({exc})"
            self.app.call_from_thread(self._reloaded, rows, gone)
        finally:
            self.app.call_from_thread(self._reload.done)

    def _reloaded(self, rows: list[SkillInfo], gone: str) -> None:
        if not self.is_attached:      # closed meanwhile
            return
        self.gone = gone
        self.query_one("#history-title", Label).update(self._title())
        self._rows = rows
        self._fill()

    # -- picking ------------------------------------------------------------------------------
    def on_data_table_row_selected(self, event: DataTable.RowSelected) -> None:
        self.action_pick()

    def action_pick(self) -> None:
        if self.gone:
            self.notify(f"{self.skill_name} is gone: nothing to restore here (u undeletes)",
                        severity="warning")
            return
        table = self.query_one(DataTable)
        row = table.cursor_row
        if row <= 0:
            self.notify("that is the current version", severity="warning")
            return
        self.dismiss(self._rows[row].version)

    def action_cancel(self) -> None:
        self.dismiss(None)
