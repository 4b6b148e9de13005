"""Table of every skill: name, kind, version, author, updated, where used."""

from __future__ import annotations

from textual.widgets import DataTable

from engine.store import SkillInfo


class SkillTable(DataTable[str]):
    """Rows keyed by skill name; ``used`` maps a name to the number of behaviour references."""

    DEFAULT_CSS = """
    SkillTable { height: 1fr; border: round $secondary; }
    """

    def __init__(self, **kwargs: object) -> None:
        super().__init__(cursor_type="row", zebra_stripes=True, **kwargs)  # type: ignore[arg-type]
        self.infos: dict[str, SkillInfo] = {}

    def on_mount(self) -> None:
        self.border_title = "Skills"
        self.add_columns("name", "kind", "v", "author", "updated", "used")

    def show(self, infos: list[SkillInfo], used: dict[str, int]) -> None:
        """Replace the rows, keeping the cursor on the same name when it still exists."""
        current = self.selected_name()
        self.clear()
        self.infos = {i.name: i for i in infos}
        for i in infos:
            author = i.provenance.author if i.provenance else i.written_by
            self.add_row(i.name, i.kind, str(i.version), author,
                         i.written_at[5:16].replace("T", " "), str(used.get(i.name, 0)),
                         key=i.name)
        names = [i.name for i in infos]
        if current in names:
            self.move_cursor(row=names.index(current))

    def selected_name(self) -> str | None:
        """Name under the cursor."""
        if self.row_count == 0:
            return None
        key = self.coordinate_to_cell_key(self.cursor_coordinate).row_key.value
        return None if key is None else str(key)
