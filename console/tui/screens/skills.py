"""The Skills screen: every skill with kind, version, author, time and where it is used;
details with a plot (the AL-DMP speed profile too); history with restore; delete to the trash,
undelete; rename. Deleting or renaming a skill that behaviours use is refused by the engine's
where-used rule (:mod:`engine.operations.skill_lifecycle`); the refusal dialog offers to do it
anyway. All store work runs on worker threads.

The table follows the store: every change (this console, another console, the CLI) is told
by the app (:class:`console.tui.app.StoreView`) and re-read at once while the screen shows,
or when it shows again; an open history dialog follows too."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, cast

import numpy as np
from textual import work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.screen import Screen
from textual.widgets import DataTable, Footer, Static

from engine.errors import EngineError
from engine.operations.rollout import reproduce
from engine.operations.skill_lifecycle import SkillLifecycle
from engine.store import SkillInfo
from engine.where_used import SkillInUse
from skills.arclength import speeds_and_arc_length
from skills.errors import SkillsError

from ..store_watch import Coalesce
from ..widgets.screen_tabs import ScreenTabs
from ..widgets.skill_plot import SkillPlot
from ..widgets.skill_table import SkillTable
from .dialogs import ConfirmDialog, InUseDialog, PromptDialog
from .history_dialog import HistoryDialog

if TYPE_CHECKING:
    from ..app import CellConsole


class SkillsScreen(Screen[None]):
    """Browse and manage the skill store."""

    BINDINGS = [
        Binding("h", "history", "History", tooltip="Replaced versions; restore one"),
        Binding("d", "delete", "Delete", tooltip="Move the skill to the trash"),
        Binding("u", "undelete", "Undelete", show=False,     # the footer keeps room for ^q
                tooltip="Bring a skill back from the trash"),
        Binding("n", "rename", "Rename"),
        Binding("p", "toggle_plot", "Plot", tooltip="Plot the path or the speed profile"),
        Binding("ctrl+r", "refresh", "Refresh"),
    ]

    def __init__(self) -> None:
        super().__init__()
        self.used: dict[str, list[str]] = {}
        self.plot_speed = False
        self._shown = ""
        self._shown_version: tuple[str, int, str] | None = None
        self._reload = Coalesce(self.load)
        self._stale = False

    @property
    def console(self) -> CellConsole:
        return cast("CellConsole", self.app)

    @property
    def lifecycle(self) -> SkillLifecycle:
        """Delete, rename, restore, undelete with the where-used rule."""
        ctx = self.console.ctx
        return SkillLifecycle(ctx.store, ctx.workspace.behaviours_dir)

    def compose(self) -> ComposeResult:
        yield ScreenTabs()
        with Vertical():
            yield SkillTable()
            with Horizontal(id="skill-details"):
                yield Static(id="skill-info")
                yield SkillPlot(id="skill-plot")
        yield Footer()

    def on_mount(self) -> None:
        self.query_one(SkillTable).focus()
        self.action_refresh()

    def on_screen_resume(self) -> None:
        self.action_refresh()

    def on_store_change(self, stamp: object) -> None:
        """The store changed somewhere: re-read now when shown, else when shown again."""
        if self.is_current:
            self.action_refresh()
        else:
            self._stale = True

    # -- loading ----------------------------------------------------------------------------
    def action_refresh(self) -> None:
        self._stale = False
        self._reload.request()

    @work(thread=True, group="skills-load", exit_on_error=False)
    def load(self) -> None:
        """Read the skills and where they are used (off the UI thread; one at a time)."""
        try:
            ctx = self.console.ctx
            try:
                infos = ctx.store.entries()
                usage = self.lifecycle.usage([i.name for i in infos])
            except EngineError as exc:
                self.app.call_from_thread(self.notify, str(exc), severity="error")
                return
            used = {name: [str(r) for r in found.references] for name, found in usage.items()}
            self.app.call_from_thread(self._loaded, infos, used)
        finally:
            self.app.call_from_thread(self._reload.done)

    def _loaded(self, infos: list[SkillInfo], used: dict[str, list[str]]) -> None:
        self.used = used
        table = self.query_one(SkillTable)
        table.show(infos, {k: len(v) for k, v in used.items()})
        if not infos:
            self._shown_version = None
            self.query_one("#skill-info", Static).update(
                "No skills yet. Teach one on the Teach screen (F1): mark with a, save with "
                "ctrl+s.")
            self.query_one(SkillPlot).show_message("no skill")
        else:
            self._show_selected()

    def on_data_table_row_highlighted(self, event: DataTable.RowHighlighted) -> None:
        self._show_selected()

    def _show_selected(self) -> None:
        name = self.query_one(SkillTable).selected_name()
        if name is None:
            return
        info = self.query_one(SkillTable).infos.get(name)
        if info is None:
            return
        prov = info.provenance
        refs = self.used.get(name, [])
        lines = [f"[b]{name}[/b]  {info.kind} v{info.version}",
                 f"by {info.written_by}", f"at {info.written_at[:19].replace('T', ' ')}",
                 f"source {prov.source}" + (f", tool {prov.cell_state.get('tool') or '-'}"
                                            if prov.cell_state else ""),
                 f"used in {len(refs)}: " + ", ".join(r.rsplit('/', 1)[-1] for r in refs[:3])]
        if info.description:
            lines.append(info.description[:80])
        self.query_one("#skill-info", Static).update("\n".join(lines))
        shown = (name, info.version, info.written_at)
        if shown != self._shown_version:     # a re-read of the same version keeps the plot
            self._shown = name
            self._shown_version = shown
            self.plot(name)

    @work(thread=True, exclusive=True, group="skills-plot", exit_on_error=False)
    def plot(self, name: str) -> None:

        store = self.console.ctx.store
        try:
            skill = store.get(name)
            if skill.kind in ("joint_pose", "cartesian_pose"):
                values = skill.payload.get("q") or skill.payload.get("pose") or []
                self.app.call_from_thread(self._plot_message,
                                          f"{skill.kind}: " + " ".join(f"{v:.2f}"
                                                                      for v in values))
                return
            t, y, columns = reproduce(skill, 0.01)
        except (EngineError, SkillsError) as exc:
            self.app.call_from_thread(self._plot_message, str(exc)[:60])
            return
        self.app.call_from_thread(self._plot_data, name, skill.kind, t, y, columns)

    def _plot_message(self, text: str) -> None:
        self.query_one(SkillPlot).show_message(text)

    def _plot_data(self, name: str, kind: str, t: np.ndarray, y: np.ndarray,
                   columns: list[str]) -> None:
        if name != self._shown:
            return
        plot = self.query_one(SkillPlot)
        if self.plot_speed and t.size >= 2:
            sdot, _ = speeds_and_arc_length(t, y)
            plot.show(f"{name}: speed profile" + (" (AL-DMP time law)" if kind == "aldmp"
                                                  else ""), t, sdot[:, None], ["speed"])
        else:
            plot.show(f"{name} ({kind})", t, y, columns)

    def action_toggle_plot(self) -> None:
        self.plot_speed = not self.plot_speed
        self._shown_version = None
        if self._shown:
            self.plot(self._shown)

    # -- management -------------------------------------------------------------------------
    def _selected(self) -> SkillInfo | None:
        table = self.query_one(SkillTable)
        name = table.selected_name()
        if name is None:
            self.notify("no skill selected", severity="warning")
            return None
        return table.infos.get(name)

    def _store_op(self, label: str, fn: Callable[[], str],
                  anyway: Callable[[], None] | None = None) -> None:
        """Run ``fn`` on a worker and tell the outcome; a where-used refusal opens the refusal
        dialog, whose ``y`` calls ``anyway``."""
        self._run_store_op(label, fn, anyway)

    @work(thread=True, group="skills-op", exit_on_error=False)
    def _run_store_op(self, label: str, fn: Callable[[], str],
                      anyway: Callable[[], None] | None) -> None:
        try:
            result = fn()
        except SkillInUse as exc:
            self.app.call_from_thread(self._refused, exc, anyway)
            return
        except EngineError as exc:
            self.app.call_from_thread(self.notify, f"{label} failed: {exc}", severity="error")
            return
        self.app.call_from_thread(self.notify, f"{label}: {result}")
        self.app.call_from_thread(self.action_refresh)

    def _refused(self, refusal: SkillInUse, anyway: Callable[[], None] | None) -> None:
        def answered(yes: bool | None) -> None:
            if yes and anyway is not None:
                anyway()
            else:
                self.notify(f"{refusal.where_used.name} is unchanged")

        self.app.push_screen(InUseDialog(refusal), answered)

    def action_history(self) -> None:
        info = self._selected()
        if info is None:
            return
        store = self.console.ctx.store
        try:
            history = store.history(info.name)
        except EngineError as exc:
            self.notify(str(exc), severity="error")
            return
        if not history:
            self.notify(f"{info.name} has no older versions")
            return
        life = self.lifecycle

        def picked(version: int | None) -> None:
            if version is None or not self.console.require_control():
                return
            self._store_op("restore", lambda: f"{info.name} v{version} restored as "
                           f"v{life.restore(info.name, version).version}")

        self.app.push_screen(HistoryDialog(info.name, info, history, store=store), picked)

    def action_delete(self) -> None:
        info = self._selected()
        if info is None or not self.console.require_control():
            return
        self._check_delete(info)

    @work(thread=True, group="skills-op", exit_on_error=False)
    def _check_delete(self, info: SkillInfo) -> None:
        """Ask the engine first: a skill in use opens the refusal, a free one the question."""
        try:
            self.lifecycle.check_delete(info.name)
        except SkillInUse as exc:
            self.app.call_from_thread(self._refused, exc, lambda: self._delete(info, True))
            return
        except EngineError as exc:
            self.app.call_from_thread(self.notify, f"delete failed: {exc}", severity="error")
            return
        self.app.call_from_thread(self._confirm_delete, info)

    def _confirm_delete(self, info: SkillInfo) -> None:
        def answered(yes: bool | None) -> None:
            if yes:
                self._delete(info, False)

        self.app.push_screen(ConfirmDialog(f"Delete {info.name}?",
                                           f"Move {info.name} v{info.version} to the trash "
                                           "(its history is kept).", markup=False), answered)

    def _delete(self, info: SkillInfo, force: bool) -> None:
        life = self.lifecycle

        def delete() -> str:
            done = life.delete(info.name, force=force, expected_version=info.version)
            return f"{info.name} moved to the trash (v{done.info.version}); u undeletes"

        self._store_op("delete", delete, lambda: self._delete(info, True))

    def action_undelete(self) -> None:
        if not self.console.require_control():
            return
        life = self.lifecycle
        trash = [t.name for t in self.console.ctx.store.trash()]
        if not trash:
            self.notify("the trash is empty")
            return

        def named(name: str | None) -> None:
            if name:
                self._store_op("undelete", lambda: f"{name} is back as v"
                               f"{life.undelete(name).version}")

        self.app.push_screen(PromptDialog("Undelete which skill?", value=trash[-1],
                                          hint="in the trash: " + ", ".join(trash[-6:])), named)

    def action_rename(self) -> None:
        info = self._selected()
        if info is None or not self.console.require_control():
            return

        def named(new: str | None) -> None:
            if new and new != info.name:
                self._rename(info, new, False)

        self.app.push_screen(PromptDialog(f"Rename {info.name} to:", value=info.name), named)

    def _rename(self, info: SkillInfo, new: str, force: bool) -> None:
        life = self.lifecycle

        def rename() -> str:
            done = life.rename(info.name, new, force=force, expected_version=info.version)
            return f"{info.name} -> {done.skill.name}"

        self._store_op("rename", rename, lambda: self._rename(info, new, True))
