"""The KPI report (Run@Rate, thesis 4.1.3, Table 4.4 and Fig. 4.3), written once for the
command line (``cell kpi report``) and the console's Sequences screen.

What an operator asks for is "the last N runs of a behaviour": :func:`select_runs` picks the
runs that have ended (a run still going has not measured everything yet; it is counted apart,
never in the figures), :func:`kpi_report` computes the statistics of :mod:`engine.kpi` over
them. The front ends show the result as plain data made here: :func:`kpi_cells` (the figures
of one KPI as text, "n/a" where a number would not be honest), :func:`na_notes` (why),
:func:`report_lines` (the whole report as lines) and :func:`histogram_lines` (Fig. 4.3 for a
terminal, on the bins of :func:`engine.kpi.histogram_edges`, the same as the ``--plot``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..behaviours.journal import RunSummary, list_runs
from ..errors import BadInput
from ..kpi import (
    CPK_REQUIRED,
    KpiStats,
    RunAtRate,
    expected_counts,
    histogram_edges,
    run_at_rate,
    run_sample,
)
from ..store import SkillStore

#: Runs the console's KPI view starts with (Table 4.4 was measured on 40 headlight pairs).
DEFAULT_LAST = 40
#: The figures of one KPI, in the order of Table 4.4 (what :func:`kpi_cells` gives).
FIGURES = ("LSL", "USL", "target", "success %", "n", "µ", "σ", "Cp", "Cpk",
           f"Cpk≥{CPK_REQUIRED}")
#: A run of this index status has not ended.
IN_PROGRESS = "running"


@dataclass(frozen=True)
class RunSelection:
    """The runs a report is over: the ``last`` ended runs of ``behaviour`` (None: all).

    Attributes
    ----------
    behaviour : str or None
    last : int or None
    runs : tuple of RunSummary
        Ended runs, oldest first.
    in_progress : tuple of str
        Ids of the runs of the behaviour still going (not in the figures).
    """

    behaviour: str | None
    last: int | None
    runs: tuple[RunSummary, ...]
    in_progress: tuple[str, ...]

    @property
    def key(self) -> tuple[Any, ...]:
        """Equal for two selections whose report is the same (an ended run's journal does
        not change): a view re-reads the journals only when this changed."""
        return (self.behaviour, self.last, self.in_progress,
                tuple((r.run, r.status, r.outcome, r.ended) for r in self.runs))


def select_runs(store: SkillStore, *, behaviour: str | None = None, last: int | None = None
                ) -> RunSelection:
    """The ``last`` most recent ended runs of ``behaviour`` (every behaviour when None), and
    the ids of its runs in progress. Reads the runs' index only (cheap).

    Raises
    ------
    BadInput
        ``last`` < 1.
    """
    if last is not None and last < 1:
        raise BadInput(f"Expected the number of runs to report on to be >= 1, got {last}")
    listed = list_runs(store.db, behaviour=behaviour)
    ended = [r for r in listed if r.status != IN_PROGRESS]
    return RunSelection(behaviour, last, tuple(ended[-last:] if last else ended),
                        tuple(r.run for r in listed if r.status == IN_PROGRESS))


@dataclass(frozen=True)
class KpiReport:
    """A Run@Rate report: the runs it is over and their statistics."""

    selection: RunSelection
    rate: RunAtRate

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON: :meth:`engine.kpi.RunAtRate.to_dict` plus the selection."""
        return {**self.rate.to_dict(), "behaviour": self.selection.behaviour,
                "last": self.selection.last,
                "run_ids": [r.run for r in self.selection.runs],
                "in_progress": list(self.selection.in_progress)}


def kpi_report(store: SkillStore, selection: RunSelection | None = None, *,
               behaviour: str | None = None, last: int | None = None) -> KpiReport:
    """The report over ``selection`` (else :func:`select_runs` of ``behaviour`` and
    ``last``): reads each selected run's journal."""
    sel = selection or select_runs(store, behaviour=behaviour, last=last)
    return KpiReport(sel, run_at_rate(run_sample(store.db, s) for s in sel.runs))


# -- the report as text -------------------------------------------------------------------
def number_text(v: float | None, digits: int = 3) -> str:
    """A figure as shown: ``n/a`` for None, fixed point, exponent past 1e5."""
    if v is None:
        return "n/a"
    return f"{v:.{digits}f}" if abs(v) < 1e5 else f"{v:.2e}"


def limit_text(v: float | None) -> str:
    """A specification limit or target as shown (``/`` when there is none, as Table 4.4)."""
    return "/" if v is None else f"{v:g}"


def verdict_text(k: KpiStats) -> str:
    """``yes`` (Cpk >= 1.33), ``NO``, or ``n/a``."""
    return {"confirmed": "yes", "not confirmed": "NO"}.get(k.verdict, "n/a")


def kpi_cells(k: KpiStats) -> tuple[str, ...]:
    """The figures of one KPI as text, in the order of :data:`FIGURES`."""
    return (limit_text(k.lsl), limit_text(k.usl), limit_text(k.target),
            f"{k.success_rate:.2f}", str(k.n), number_text(k.mean), number_text(k.std),
            number_text(k.cp, 2), number_text(k.cpk, 2), verdict_text(k))


def unit_text(k: KpiStats) -> str:
    """``mm``, ``OK/NOK`` for a binary KPI, or ""."""
    return k.unit or ("OK/NOK" if k.binary else "")


def na_notes(kpis: Sequence[KpiStats], width: int | None = None) -> list[str]:
    """Why Cp and Cpk are ``n/a``: one line per reason of the measured KPIs (naming the KPIs
    it holds for), one for the binary ones (without their names when that line would be
    longer than ``width``)."""
    reasons: dict[str, list[str]] = {}
    for k in kpis:
        if k.capability_na and not k.binary:
            reasons.setdefault(k.capability_na, []).append(k.name)
    notes = [f"n/a {', '.join(names)}: {reason}" for reason, names in reasons.items()]
    binary = [k.name for k in kpis if k.binary]
    if binary:
        line = f"n/a {', '.join(binary)}: binary OK/NOK, success rate only"
        notes.append(line if width is None or len(line) <= width
                     else "n/a OK/NOK KPIs: success rate only")
    return notes


def summary_line(report: KpiReport) -> str:
    """Runs, behaviours, finished runs and the runs still going."""
    rep, sel = report.rate, report.selection
    going = len(sel.in_progress)
    return (f"runs: {rep.runs} ({', '.join(rep.behaviours) or sel.behaviour or 'none'}), "
            f"finished: {rep.finished} ({number_text(rep.run_success_rate, 1)} %)"
            + (f", {going} in progress (not counted)" if going else ""))


#: Columns of the report's table: one row per KPI (:func:`table_rows`), Table 4.4's figures.
TABLE_COLUMNS = ("KPI", "n", "LSL", "USL", "target", "success %", "mean", "sigma", "Cp", "Cpk",
                 f"Cpk >= {CPK_REQUIRED}")
#: Lays out a table: ``(columns, rows) -> lines``.
TableFormat = Callable[[Sequence[str], Sequence[Sequence[str]]], list[str]]


def table_rows(kpis: Sequence[KpiStats]) -> list[list[str]]:
    """One row of :data:`TABLE_COLUMNS` per KPI: its name with the unit, then
    :func:`kpi_cells` (n first)."""
    rows = []
    for k in kpis:
        lsl, usl, target, success, n, mean, std, cp, cpk, verdict = kpi_cells(k)
        unit = unit_text(k)
        rows.append([k.name + (f" [{unit}]" if unit else ""), n, lsl, usl, target, success,
                     mean, std, cp, cpk, verdict])
    return rows


def fixed_table(columns: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    """Header, rule and rows: the first column left-aligned, the last after two spaces, the
    others right-aligned, each as wide as its longest text plus two."""
    widths = [max([len(c), *(len(r[j]) for r in rows)]) for j, c in enumerate(columns)]

    def line(texts: Sequence[str]) -> str:
        middle = "".join(f"{t:>{w + 2}}" for t, w in zip(texts[1:-1], widths[1:-1],
                                                         strict=True))
        return f"{texts[0]:<{widths[0]}}{middle}  {texts[-1]}".rstrip()

    header = line(columns)
    return [header, "-" * len(header), *(line(r) for r in rows)]


def report_lines(report: KpiReport, table: TableFormat = fixed_table) -> list[str]:
    """The text report: the runs, one row per KPI with the columns of Table 4.4 (laid out by
    ``table``: a terminal's front end passes one sized to it), the reasons of every ``n/a``,
    the NOK reasons and the acceptance verdicts."""
    rep = report.rate
    lines = [summary_line(report)]
    if rep.cycle_mean is not None:
        lines.append(f"cycle time [s]: mean {rep.cycle_mean:.1f}, sigma "
                     f"{number_text(rep.cycle_std, 1)}, min {number_text(rep.cycle_min, 1)}, "
                     f"max {number_text(rep.cycle_max, 1)}")
    if not rep.kpis:
        lines.append("no KPIs recorded (measure states write them; run a behaviour with "
                     "`cell run NAME --repeat N`)")
        return lines
    lines += ["", *table(TABLE_COLUMNS, table_rows(rep.kpis))]
    notes = na_notes(rep.kpis)
    if notes:
        lines += ["", *notes]
    reasons = [(k.name, r) for k in rep.kpis for r in k.nok_reasons]
    if reasons:
        lines.append("")
        lines += [f"NOK {name}: {r}" for name, r in reasons[:10]]
        if len(reasons) > 10:
            lines.append(f"NOK ... and {len(reasons) - 10} more reasons (--json lists them)")
    capable = [k for k in rep.kpis if k.capable is not None]
    if capable:
        lines.append(f"process confirmed (Cpk >= {CPK_REQUIRED}): " + ", ".join(
            f"{k.name} {'yes' if k.capable else 'NO'}" for k in capable))
    return lines


# -- Fig. 4.3 for a terminal --------------------------------------------------------------
@dataclass(frozen=True)
class KpiHistogram:
    """The histogram of one measured KPI (Fig. 4.3) as numbers.

    Attributes
    ----------
    edges : array, shape (n_bins + 1,)
        :func:`engine.kpi.histogram_edges` of its values and limits.
    counts : array of int, shape (n_bins,)
        Measurements per bin.
    expected : array, shape (n_bins,)
        Counts the fitted Gaussian expects per bin (zeros when sigma = 0).
    """

    kpi: KpiStats
    edges: np.ndarray
    counts: np.ndarray
    expected: np.ndarray


def kpi_histogram(k: KpiStats) -> KpiHistogram | None:
    """The histogram of ``k``; None for a binary KPI or one without values."""
    if k.binary or not k.values:
        return None
    edges = histogram_edges(k.values, k.lsl, k.usl)
    counts, _ = np.histogram(np.asarray(k.values, dtype=np.float64), edges)
    expected = np.zeros(len(counts))
    if k.std and k.mean is not None:
        expected = expected_counts(edges, k.n, k.mean, k.std)
    return KpiHistogram(k, edges, counts, expected)


def _digits(step: float) -> int:
    """Decimals that tell two bin edges ``step`` apart (0 to 4)."""
    if step <= 0.0:
        return 3
    return int(min(4, max(0, -np.floor(np.log10(step)) + 1)))


def histogram_lines(k: KpiStats, *, width: int = 72, height: int = 8, fill: str = "#"
                    ) -> list[str]:
    """Fig. 4.3 for a terminal: one column per bin (:func:`kpi_histogram`), ``fill`` up to
    the measured count, ``*`` at the count the fitted Gaussian expects, and ``L``, ``T``,
    ``U`` on the axis where LSL, target and USL are. Empty for binary or unmeasured KPIs.

    Parameters
    ----------
    k : KpiStats
    width : int
        Characters per line (the lines are at most this long; >= 20). A bin takes
        ``(width - gutter) // n_bins`` columns, at least one: bins past the width are not
        drawn (every one is from ``width`` >= :data:`engine.kpi.MAX_BINS` + 4 on).
    height : int
        Rows of bars (>= 2); the lines are ``height + 3``: title, bars, axis, labels.
    """
    hist = kpi_histogram(k)
    if hist is None:
        return []
    width, height = max(20, width), max(2, height)
    counts, expected, edges = hist.counts, hist.expected, hist.edges
    top = max(int(counts.max()), int(np.ceil(expected.max())), 1)
    gutter = len(str(top)) + 1
    n_bins = len(counts)
    col = max(1, (width - gutter) // n_bins)
    plot_w = min(width - gutter, col * n_bins)
    unit = unit_text(k)
    name = f"{k.name}{f' [{unit}]' if unit else ''}"
    titles = [f"{name}: {fill} measured (n {k.n})" + (", * fitted Gaussian"
                                                      if expected.any() else ""),
              f"{name}: {fill} n {k.n}" + (", * Gaussian" if expected.any() else "")]
    title = next((t for t in titles if len(t) <= width), titles[-1])
    rows = [[" "] * plot_w for _ in range(height)]          # rows[0] is the top row
    for i in range(n_bins):
        bar = int(round(height * counts[i] / top))
        bar = max(bar, 1) if counts[i] else 0
        for r in range(bar):
            for c in range(i * col, min((i + 1) * col, plot_w)):
                rows[height - 1 - r][c] = fill
        star = int(round(height * expected[i] / top))
        mid = i * col + col // 2
        if star >= 1 and mid < plot_w:
            rows[height - star][mid] = "*"
    lines = [title[:width]]
    for r, row in enumerate(rows):
        label = str(top) if r == 0 else ""
        lines.append(f"{label:>{gutter - 1}}│{''.join(row)}".rstrip())
    axis = ["─"] * plot_w
    lo, hi = float(edges[0]), float(edges[-1])
    marks = []
    for v, letter in ((k.lsl, "L"), (k.target, "T"), (k.usl, "U")):
        if v is None:
            continue
        x = int((v - lo) / (hi - lo) * plot_w) if hi > lo else 0
        axis[min(max(x, 0), plot_w - 1)] = letter
        marks.append(f"{letter} {v:g}" + ("" if lo <= v <= hi else " off scale"))
    lines.append(f"{'0':>{gutter - 1}}└{''.join(axis)}")
    d = _digits(float(edges[1] - edges[0]))
    left, right = f"{lo:.{d}f}", f"{hi:.{d}f}"
    middle = "  ".join(marks)
    room = plot_w - len(left) - len(right)
    middle = f" {middle} " if len(middle) + 2 <= room else " "
    lines.append(" " * gutter + f"{left}{middle:^{max(room, 1)}}{right}")
    return [line[:width] for line in lines]
