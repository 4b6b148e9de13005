"""The capture buffer: each mark or recording with time, tool and cell state."""

from __future__ import annotations

from textual.widgets import DataTable

from engine.demonstration import Capture


class CaptureBuffer(DataTable[str]):
    """Table of :class:`Capture` rows, newest last; the cursor selects the one to save."""

    DEFAULT_CSS = """
    CaptureBuffer { height: 1fr; border: round $secondary; }
    """

    def __init__(self, **kwargs: object) -> None:
        super().__init__(cursor_type="row", zebra_stripes=True, **kwargs)  # type: ignore[arg-type]
        self.captures: dict[str, Capture] = {}

    def on_mount(self) -> None:
        self.border_title = "Captures · c calibrate"
        self.add_columns("#", "what", "time", "tool", "rail", "table")

    def add_capture(self, capture: Capture) -> None:
        """Append ``capture`` and select it."""
        key = str(capture.id)
        self.captures[key] = capture
        st = capture.cell_state
        self.add_row(key, capture.summary(), capture.taken_at[11:19], capture.tool or "-",
                     f"{st.get('rail_position', 0.0):.3f}", str(st.get("table_index", "-")),
                     key=key)
        self.move_cursor(row=self.row_count - 1)

    def selected(self) -> Capture | None:
        """The capture under the cursor."""
        if self.row_count == 0:
            return None
        key = self.coordinate_to_cell_key(self.cursor_coordinate).row_key.value
        return self.captures.get(str(key))

    def discard_selected(self) -> Capture | None:
        """Remove the capture under the cursor and return it."""
        cap = self.selected()
        if cap is not None:
            self.remove_row(str(cap.id))
            del self.captures[str(cap.id)]
        return cap

    def recordings(self) -> list[Capture]:
        """Every recording in the buffer, oldest first."""
        return [c for c in self.captures.values() if c.type == "recording"]
