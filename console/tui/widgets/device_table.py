"""Device states of the cell, one row per device."""

from __future__ import annotations

from typing import Any

from rich.table import Table
from rich.text import Text
from textual.reactive import reactive
from textual.widgets import Static

from ..cell_driver import CellSnapshot


def _flag(ok: bool, yes: str, no: str) -> Text:
    return Text(yes, style="green") if ok else Text(no, style="bold yellow")


class DeviceTable(Static):
    """Rows of devices and their state from a :class:`CellSnapshot` (and ``cell.status()``)."""

    DEFAULT_CSS = """
    DeviceTable { border: round $secondary; height: 12; padding: 0 1; }
    """

    snapshot: reactive[CellSnapshot | None] = reactive(None, always_update=True)

    def on_mount(self) -> None:
        self.border_title = "Devices"

    def render(self) -> Table | Text:
        s = self.snapshot
        if s is None:
            return Text("no cell connected", style="italic")
        t = Table.grid(padding=(0, 1))
        t.add_column(style="bold")
        t.add_column()
        arm = "protective stop: " + s.protective_stop if s.protective_stop else (
            "gravity comp" if s.gravity_compensation else ("moving" if s.moving else "holding"))
        t.add_row("arm", Text(arm, style="bold red" if s.protective_stop else ""))
        t.add_row("changer", Text.assemble(_flag(s.locked, "locked", "open"), " air ",
                                           _flag(s.air, "on", "off"), f" {s.attached or '-'}"))
        t.add_row("rail", Text.assemble(f"{s.rail_position:.3f} m ",
                                        _flag(s.rail_brakes, "braked", "FREE")))
        idx = "-" if s.table_index is None else str(s.table_index)
        t.add_row("table", Text.assemble(f"index {idx} ", _flag(s.plungers, "plunged", "FREE")))
        for name, brakes in s.hexapod_brakes.items():
            margin = _hexapod_margin(s.status, name)
            t.add_row(name, Text.assemble(_flag(brakes, "braked", "FREE"),
                                          f" margin {margin}" if margin else ""))
        tools = s.status.get("tools", {}) if isinstance(s.status, dict) else {}
        for name, st in tools.items() if isinstance(tools, dict) else []:
            docked = bool(st.get("docked")) if isinstance(st, dict) else False
            t.add_row(name, _flag(docked, "docked", "mounted"))
        return t


def _hexapod_margin(status: dict[str, Any], name: str) -> str:
    hexa = status.get("hexapods", {}) if isinstance(status, dict) else {}
    entry = hexa.get(name) if isinstance(hexa, dict) else None
    if isinstance(entry, dict) and isinstance(entry.get("min_margin"), int | float):
        return f"{1000 * float(entry['min_margin']):.1f} mm"
    return ""
