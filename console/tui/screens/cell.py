"""The Cell screen: device states and a picture of the simulated cell (half-block pixels)."""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, cast

import numpy as np
from textual import work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.screen import Screen
from textual.widgets import Footer

from engine.errors import EngineError
from engine.events import DeviceEvent, WristEvent
from engine.operations.recover import Survey, survey_cell
from engine.operations.runs_launch import LaunchRequest, launch
from engine.ports import Cell

from ..cell_driver import CellSnapshot
from ..widgets.device_table import DeviceTable
from ..widgets.halfblock_image import HalfblockImage
from ..widgets.journal_log import JournalLog, device_text
from ..widgets.screen_tabs import ScreenTabs
from .dialogs import ConfirmDialog

if TYPE_CHECKING:
    from ..app import CellConsole


def read_png(path: Path) -> np.ndarray:
    """RGB (H, W, 3) uint8 of a PNG file."""
    import matplotlib.image as mpimg

    img = mpimg.imread(str(path))
    if img.dtype != np.uint8:
        img = (np.clip(img, 0.0, 1.0) * 255).astype(np.uint8)
    return np.ascontiguousarray(img[..., :3])


class CellScreen(Screen[None]):
    """Devices and picture."""

    BINDINGS = [Binding("s", "snapshot", "Picture"), Binding("e", "safe_stop", "Safe stop"),
                Binding("R", "recover", "Recover",
                        tooltip="Bring the cell to its safe state after an interruption "
                                "(says what it will do and asks first; `cell recover`)")]

    @property
    def console(self) -> CellConsole:
        return cast("CellConsole", self.app)

    def compose(self) -> ComposeResult:
        yield ScreenTabs()
        with Horizontal():
            with Vertical(id="cell-left"):
                yield DeviceTable()
                yield JournalLog("Device events", id="device-events")
            yield HalfblockImage(id="cell-picture")
        yield Footer()

    def on_mount(self) -> None:
        self.watch(self.app, "snapshot", self._show)
        picture = self.query_one(HalfblockImage)
        picture.message = ("s: render the cell" if self.console.ctx.renderer else
                           "no picture: the cell has no renderer")
        if self.console.ctx.renderer is not None:
            self.set_timer(0.5, self.action_snapshot)

    def _show(self, snap: CellSnapshot | None) -> None:
        self.query_one(DeviceTable).snapshot = snap

    def on_cell_events(self, wrist: list[WristEvent], events: list[DeviceEvent]) -> None:
        log = self.query_one("#device-events", JournalLog)
        for ev in events:
            colour = {"error": "red", "warning": "yellow"}.get(ev.level, "white")
            log.add(f"[{colour}]{ev.time:7.2f} {device_text(ev.device, ev.message)}[/]")

    def action_snapshot(self) -> None:
        if self.console.ctx.renderer is None:
            self.notify("this cell has no renderer (fake cell)", severity="warning")
            return
        self.query_one(HalfblockImage).message = "rendering ..."
        self.render_picture()

    def render_picture(self) -> None:
        """Render on the cell driver's thread (the renderer needs the live cell; about 20 ms
        of TinyRenderer at 160x120) and decode the PNG there too."""
        renderer = self.console.ctx.renderer
        if renderer is None:
            return

        def draw(cell: Cell) -> np.ndarray:
            with tempfile.TemporaryDirectory() as tmp:
                out = Path(tmp) / "cell.png"
                renderer(cell, out)
                return read_png(out)

        self.console.cell_call(draw, self._rendered)

    def _rendered(self, rgb: np.ndarray | None, error: BaseException | None) -> None:
        if rgb is None:
            self._failed(str(error))
            return
        self.query_one(HalfblockImage).image = rgb

    def _failed(self, reason: str) -> None:
        self.query_one(HalfblockImage).message = f"no picture: {reason}"[:70]

    def action_safe_stop(self) -> None:
        if self.console.require_control():
            self.console.cell_call(lambda cell: cell.safe_stop(),
                                   lambda r, e: self.notify("safe stop: brakes engaged, arm "
                                                            "holding" if e is None else str(e)))

    # -- recovery ---------------------------------------------------------------------------
    def action_recover(self) -> None:
        """Survey the cell (what is not safe, what recovery will do), ask, then launch the
        built-in ``recover`` behaviour like any run (its outcome shows in Sequences)."""
        if self.console.require_control():
            self.console.cell_call(survey_cell, self._surveyed)

    def _surveyed(self, found: Survey | None, error: BaseException | None) -> None:
        if found is None:
            self.notify(f"cannot survey the cell: {error}", severity="error")
            return
        if found.safe:
            self.notify(found.lines()[0])
            return
        body = "\n".join(["Recovery will:", *found.lines(),
                          "", "The robot moves; every interlock holds. It runs as the run "
                          "'recover' (see Sequences)."])

        def answered(yes: bool | None) -> None:
            if yes:
                self._launch_recovery()

        self.app.push_screen(ConfirmDialog("Recover the cell?", body, markup=False), answered)

    @work(thread=True, group="cell-recover", exit_on_error=False)
    def _launch_recovery(self) -> None:
        ctx = self.console.ctx
        command = [*ctx.run_command, "run", "--cell", str(ctx.extras.get("run_cell", "sim"))]
        try:
            status = launch(ctx.store, ctx.workspace, LaunchRequest("recover", {}, "full"),
                            command=command, user=ctx.user)
        except EngineError as exc:
            self.app.call_from_thread(self.notify, f"recovery not started: {exc}",
                                      severity="error")
            return
        self.app.call_from_thread(
            self.notify, f"recovery launched ({status.launch}): its outcome shows in Sequences")
