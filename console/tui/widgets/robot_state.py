"""Live robot and cell state: joints, tool pose, what is attached, rail, table, hexapods."""

from __future__ import annotations

import numpy as np
from rich.table import Table
from rich.text import Text
from textual.reactive import reactive
from textual.widgets import Static

from ..cell_driver import CellSnapshot


def _yes(flag: bool, yes: str, no: str) -> Text:
    return Text(yes, style="bold green") if flag else Text(no, style="yellow")


class RobotState(Static):
    """Shows a :class:`CellSnapshot` (set ``snapshot``; None shows "no cell")."""

    DEFAULT_CSS = """
    RobotState { border: round $secondary; padding: 0 1; height: 13; }
    """

    snapshot: reactive[CellSnapshot | None] = reactive(None, always_update=True)

    def on_mount(self) -> None:
        self.border_title = "Robot"

    def render(self) -> Table | Text:
        s = self.snapshot
        if s is None:
            return Text("no cell connected", style="italic")
        grid = Table.grid(padding=(0, 1))
        grid.add_column(style="bold")
        grid.add_column()
        deg = np.degrees(s.q)
        grid.add_row("q1-4 °", " ".join(f"{v:6.1f}" for v in deg[:4]))
        grid.add_row("q5-7 °", " ".join(f"{v:6.1f}" for v in deg[4:]))
        p = s.tool_pose
        grid.add_row("tool m", f"{p[0]:6.3f} {p[1]:6.3f} {p[2]:6.3f}")
        grid.add_row("tool q", f"{p[3]:5.2f} {p[4]:5.2f} {p[5]:5.2f} {p[6]:5.2f}")
        mode = Text("GRAVITY COMP", style="bold black on green") if s.gravity_compensation \
            else Text("position control")
        if s.protective_stop:
            mode = Text(f"PROTECTIVE STOP: {s.protective_stop}", style="bold white on red")
        grid.add_row("mode", mode)
        tc = Text.assemble(_yes(s.locked, "locked", "unlocked"), "  air ",
                           _yes(s.air, "on", "off"), "  ",
                           (s.attached or "-", "bold cyan"))
        grid.add_row("changer", tc)
        grid.add_row("rail", Text.assemble(f"{s.rail_position:6.3f} m  brakes ",
                                           _yes(s.rail_brakes, "on", "RELEASED")))
        idx = "between" if s.table_index is None else str(s.table_index)
        grid.add_row("table", Text.assemble(f"index {idx} ({np.degrees(s.table_angle):.0f}°)"
                                            "  plungers ", _yes(s.plungers, "in", "OUT")))
        hexa = Text()
        for name, brakes in s.hexapod_brakes.items():
            hexa.append(f"{name} ")
            hexa.append_text(_yes(brakes, "braked ", "FREE "))
        grid.add_row("hexapods", hexa)
        rec = Text(f"● REC {s.n_samples} samples", style="bold red") if s.recording else \
            Text("")
        grid.add_row("t", Text.assemble(f"{s.time:8.2f} s  ", rec))
        return grid
