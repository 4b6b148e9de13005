"""The KPI view of the Sequences screen: Table 4.4 and Fig. 4.3 for the last N runs.

:class:`KpiView` is told the behaviour and N (:meth:`KpiView.ask`) and when the store changed
(:meth:`KpiView.follow`); it reads the report through :mod:`engine.operations.kpi` on a
worker, the runs' journals only when the selection of ended runs changed (a run ended, here or
anywhere). It draws Table 4.4 turned on its side (one column per KPI, one row
per figure, so that four KPIs fit 50 columns) and, below, the terminal histogram of the
selected KPI (:func:`engine.operations.kpi.histogram_lines`, sized to the room left). Every
figure and every line of text comes from :mod:`engine.operations.kpi`, as ``cell kpi report``
shows it.
"""

from __future__ import annotations

from typing import Any

from rich.text import Text
from textual import work
from textual.app import ComposeResult
from textual.containers import Vertical
from textual.reactive import reactive
from textual.widget import Widget

from engine.errors import EngineError
from engine.kpi import KpiStats
from engine.operations.kpi import (
    DEFAULT_LAST,
    FIGURES,
    KpiReport,
    histogram_lines,
    kpi_cells,
    kpi_report,
    na_notes,
    select_runs,
    unit_text,
)
from engine.store import SkillStore

from ..store_watch import Coalesce
from .text_fit import cut

#: Width of the figure names' column.
LABEL_WIDTH = 10
#: Narrowest and widest KPI column.
MIN_COLUMN, MAX_COLUMN = 9, 14


def kpi_table_text(report: KpiReport | None, width: int, selected: int = 0,
                   behaviour: str | None = None) -> Text:
    """Table 4.4 on its side for ``width`` columns: the KPI names on top (the selected one
    reversed), the figures of :data:`~engine.operations.kpi.FIGURES` below, then why each
    ``n/a`` is one. KPIs that do not fit are left out, the selected one always shown."""
    if report is None:
        return Text("reading the runs…" if behaviour else "no behaviour selected",
                    style="grey62")
    kpis = report.rate.kpis
    if not report.selection.runs:
        what = behaviour or report.selection.behaviour or "this behaviour"
        going = " (one is in progress)" if report.selection.in_progress else ""
        return Text(f"no ended run of {what} yet{going}; s starts one", style="grey62")
    if not kpis:
        return Text(f"no KPIs in the last {report.rate.runs} run(s): the behaviour has no "
                    "measure state", style="grey62")
    column = min(MAX_COLUMN, max(MIN_COLUMN, (width - LABEL_WIDTH) // len(kpis)))
    fits = max(1, (width - LABEL_WIDTH) // column)
    selected = min(max(selected, 0), len(kpis) - 1)
    first = min(max(0, selected - fits + 1), max(0, len(kpis) - fits))
    shown = list(range(first, min(len(kpis), first + fits)))
    out = Text()
    out.append(f"{'':<{LABEL_WIDTH}}")
    for i in shown:
        out.append(f"{cut(kpis[i].name, column - 1):<{column - 1}}",
                   style="reverse bold" if i == selected else "bold")
        out.append(" ")
    out.append("\n" + f"{'unit':<{LABEL_WIDTH}}", style="grey62")
    for i in shown:
        out.append(f"{cut(unit_text(kpis[i]), column - 1):<{column}}", style="grey62")
    cells = [kpi_cells(kpis[i]) for i in shown]
    for row, figure in enumerate(FIGURES):
        out.append("\n" + f"{figure:<{LABEL_WIDTH}}")
        for c in cells:
            value = c[row]
            style = {"NO": "bold red", "yes": "bold green"}.get(value, "") \
                if row == len(FIGURES) - 1 else ""
            out.append(f"{cut(value, column - 1):<{column}}", style=style)
    for note in na_notes(kpis, width):
        out.append("\n" + note, style="grey62")          # wrapped: the reason in full
    return out


def histogram_text(k: KpiStats | None, width: int, height: int) -> Text:
    """The terminal Fig. 4.3 of ``k`` in ``width`` x ``height`` cells (a line saying why there
    is none for a binary KPI)."""
    if k is None:
        return Text("")
    if k.binary:
        return Text(f"{k.name}: OK/NOK, {k.n_ok} of {k.n} OK ({k.success_rate:.2f} %); "
                    "n selects a measured KPI", style="grey62")
    lines = histogram_lines(k, width=width, height=max(2, height - 3), fill="█")
    return Text("\n".join(lines[:max(height, 1)]))


class KpiHistogram(Widget):
    """The histogram of ``kpi``, drawn to the widget's size."""

    DEFAULT_CSS = """
    KpiHistogram { height: 1fr; min-height: 5; }
    """

    kpi: reactive[KpiStats | None] = reactive(None, always_update=True)

    def render(self) -> Text:
        return histogram_text(self.kpi, self.size.width, self.size.height)


class KpiTable(Widget):
    """Table 4.4 of ``report``, the ``selected`` KPI marked (or why the runs could not be
    read: ``error``)."""

    DEFAULT_CSS = """
    KpiTable { height: auto; }
    """

    # layout=True: the table's height follows its text (one line while reading, a dozen
    # once the report is in); without it the first height stays and the figures are cut
    report: reactive[KpiReport | None] = reactive(None, always_update=True, layout=True)
    selected: reactive[int] = reactive(0, layout=True)
    behaviour: reactive[str | None] = reactive(None, layout=True)
    error: reactive[str] = reactive("", layout=True)

    def render(self) -> Text:
        if self.error:
            return Text(f"cannot read the runs: {self.error}", style="red")
        return kpi_table_text(self.report, self.size.width or 48, self.selected,
                              self.behaviour)


def first_measured(kpis: list[KpiStats]) -> int:
    """Index of the first KPI with a histogram (0 when none has one)."""
    return next((i for i, k in enumerate(kpis) if not k.binary and k.n), 0)


class KpiView(Vertical):
    """The report of ``store``'s last :attr:`last` ended runs of :attr:`behaviour`
    (:meth:`ask`), re-read on :meth:`follow`; ``selected`` picks the KPI of the histogram
    (:meth:`select_next`)."""

    DEFAULT_CSS = """
    KpiView { border: round $secondary; padding: 0 1; height: 1fr; }
    """

    def __init__(self, store: SkillStore, *, id: str | None = None) -> None:
        super().__init__(id=id)
        self.store = store
        self.report: KpiReport | None = None
        self.behaviour: str | None = None
        self.last = DEFAULT_LAST
        self.selected = 0
        self._selected_name = ""
        #: The selection whose report is shown (None: read the journals on the next read).
        self._key: tuple[Any, ...] | None = None
        self._asked: tuple[str | None, int] = (None, DEFAULT_LAST)
        self._reads = Coalesce(self.read)

    def compose(self) -> ComposeResult:
        yield KpiTable()
        yield KpiHistogram()

    def on_mount(self) -> None:
        self._show()

    def ask(self, behaviour: str | None, last: int) -> None:
        """Report on the ``last`` ended runs of ``behaviour`` (read now, on a worker; a report
        of another behaviour is never shown under this one's name meanwhile)."""
        if (behaviour, last) == self._asked and self.report is not None:
            self._reads.request()        # the same again (the behaviours were re-listed)
            return
        if behaviour != self.behaviour:
            self.report = None
        self.behaviour, self.last = behaviour, last
        self._asked = (behaviour, last)
        self._key = None
        self._show()
        self._reads.request()

    def follow(self) -> None:
        """The store changed: look at the selection of runs again (one look at a time)."""
        self._reads.request()

    @work(thread=True, group="kpi-read", exit_on_error=False)
    def read(self) -> None:
        """The selection of runs (the runs' index only); the report when it changed."""
        try:
            behaviour, last = self._asked
            if behaviour is None:
                return
            try:
                selection = select_runs(self.store, behaviour=behaviour, last=last)
                if selection.key == self._key:
                    return
                report = kpi_report(self.store, selection)
            except EngineError as exc:
                self.app.call_from_thread(self._failed, str(exc))
                return
            self.app.call_from_thread(self._read, report)
        finally:
            self.app.call_from_thread(self._reads.done)

    def _failed(self, reason: str) -> None:
        self.query_one(KpiTable).error = reason

    def _read(self, report: KpiReport) -> None:
        if (report.selection.behaviour, report.selection.last) != self._asked:
            return                       # another behaviour or N was asked for meanwhile
        self._key = report.selection.key
        self.query_one(KpiTable).error = ""
        self.show(report)

    def show(self, report: KpiReport) -> None:
        """Show ``report``, keeping the selected KPI by name."""
        self.report = report
        kpis = report.rate.kpis
        names = [k.name for k in kpis]
        self.selected = names.index(self._selected_name) if self._selected_name in names \
            else first_measured(kpis)
        self._show()

    def select_next(self) -> None:
        """The next KPI with a histogram (the next KPI when none has one)."""
        kpis = self.report.rate.kpis if self.report is not None else []
        if not kpis:
            return
        order = [(self.selected + d) % len(kpis) for d in range(1, len(kpis) + 1)]
        self.selected = next((i for i in order if not kpis[i].binary), order[0])
        self._show()

    @property
    def selected_kpi(self) -> KpiStats | None:
        kpis = self.report.rate.kpis if self.report is not None else []
        return kpis[self.selected] if 0 <= self.selected < len(kpis) else None

    def _show(self) -> None:
        if not self.is_mounted:
            return
        rep = self.report
        self.border_title = f"KPIs · {self.behaviour or '(no behaviour)'} · last {self.last}"
        if rep is None:
            self.border_subtitle = ""
        else:
            r = rep.rate
            going = len(rep.selection.in_progress)
            self.border_subtitle = (f"{r.finished}/{r.runs} finished"
                                    + (f" · {going} running" if going else ""))
        kpi = self.selected_kpi
        self._selected_name = kpi.name if kpi is not None else self._selected_name
        table = self.query_one(KpiTable)
        table.behaviour = self.behaviour
        table.selected = self.selected
        table.report = rep
        self.query_one(KpiHistogram).kpi = kpi


__all__ = ["KpiHistogram", "KpiTable", "KpiView", "first_measured", "histogram_text",
           "kpi_table_text"]
