"""``cell kpi report``: Run@Rate statistics of the recorded KPIs (thesis 4.1.3, Table 4.4).

Reads the run journals of the workspace (``cell run NAME --repeat N`` makes them) and prints,
per KPI, the success rate, mean, sigma, Cp (4.1) and Cpk (4.2) against its LSL/USL, plus the run
success rate and cycle times (:mod:`engine.operations.kpi` makes the report; the console's
Sequences screen shows the same). ``--plot FILE.png`` draws one histogram per measured KPI with the
fitted Gaussian and the limits, like Fig. 4.3; ``--hist`` prints them as text.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import click

from engine.errors import BadInput
from engine.kpi import KpiStats, gaussian_density
from engine.operations.kpi import (
    histogram_lines,
    kpi_histogram,
    kpi_report,
    number_text,
    report_lines,
)

from ._common import data_command, emit, open_store
from ._table import table_lines, terminal_width

if TYPE_CHECKING:
    from matplotlib.figure import Figure

#: Size of the ``--hist`` text histograms: characters per line, rows of bars.
HIST_WIDTH, HIST_HEIGHT = 72, 10


def kpi_figure(kpis: list[KpiStats]) -> Figure:
    """Fig. 4.3 per measured KPI, one panel each: the histogram (on the bins of
    :func:`engine.kpi.histogram_edges`, as the terminal one), the fitted Gaussian (its
    density, 4.3's red curve), LSL/USL (dashed) and target (dotted) lines, and mu, sigma, Cp
    and Cpk (with the verdict, or why they are n/a) in the legend; the x axis in the KPI's
    unit, the y axis in probability density per unit.

    Raises
    ------
    BadInput
        No KPI has measured (non-binary) values.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    hists = [h for h in map(kpi_histogram, kpis) if h is not None]
    if not hists:
        raise BadInput("nothing to plot: no measured (non-binary) KPI has values; run a "
                       "behaviour with a measure state first (`cell run NAME --repeat N`)")
    fig, axes = plt.subplots(1, len(hists), figsize=(7.0 * len(hists), 3.6), squeeze=False)
    for ax, hist in zip(axes[0], hists, strict=True):
        k = hist.kpi
        values = np.asarray(k.values)
        ax.hist(values, bins=hist.edges, density=True, color="tab:blue", alpha=0.75,
                label=f"measurements (n = {k.n}, {len(hist.counts)} bins)")
        lo, hi = float(hist.edges[0]), float(hist.edges[-1])
        pad = 0.05 * (hi - lo)
        if k.std:
            x = np.linspace(lo - pad, hi + pad, 400)
            ax.plot(x, gaussian_density(x, float(k.mean or 0.0), k.std), color="tab:red",
                    label="fitted Gaussian")
        for v, name, style in ((k.lsl, "LSL", "--"), (k.usl, "USL", "--"),
                               (k.target, "target", ":")):
            if v is not None:
                ax.axvline(v, color="black", linestyle=style, linewidth=1.0,
                           label=f"{name} {v:g}")
        ax.plot([], [], " ", label=legend_figures(k))   # the figures in the legend
        ax.set_xlim(lo - pad, hi + pad)
        ax.set_title(k.name, fontsize=10)
        ax.set_xlabel(f"{k.name} [{k.unit}]" if k.unit else k.name)
        ax.set_ylabel(f"probability density [1/{k.unit}]" if k.unit else "probability density")
        # beside the axes, not over the bars
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    fig.tight_layout()
    return fig


def legend_figures(k: KpiStats) -> str:
    """mu, sigma, Cp, Cpk and the verdict of ``k`` as the legend of Fig. 4.3 gives them."""
    unit = f" {k.unit}" if k.unit else ""
    return (f"\u03bc = {number_text(k.mean)}{unit}\n\u03c3 = {number_text(k.std)}{unit}\n"
            f"Cp = {number_text(k.cp, 2)}\nCpk = {number_text(k.cpk, 2)} ({k.verdict})"
            + (f"\n(n/a: {k.capability_na})" if k.capability_na else ""))


def plot_kpis(kpis: list[KpiStats], path: Path) -> int:
    """Write :func:`kpi_figure` to ``path`` (PNG); returns the number of panels drawn (binary
    KPIs are not plotted)."""
    fig = kpi_figure(kpis)                  # selects the Agg backend
    import matplotlib.pyplot as plt

    try:
        fig.savefig(path, dpi=120)
        return len(fig.axes)
    finally:
        plt.close(fig)


@click.group()
def kpi() -> None:
    """Key performance indicators of the recorded runs (Run@Rate, thesis 4.1.3)."""


@kpi.command("report")
@click.option("--behaviour", "behaviour", default=None, help="Only runs of this behaviour.")
@click.option("--last", type=click.IntRange(min=1), default=None,
              help="Only the most recent N ended runs.")
@click.option("--plot", "plot", type=click.Path(dir_okay=False), default=None,
              help="Write histograms like Fig. 4.3 to this PNG file.")
@click.option("--hist", is_flag=True, help="Also print Fig. 4.3 as text histograms.")
@data_command
def report_command(behaviour: str | None, last: int | None, plot: str | None, hist: bool,
                   home: str | None, as_json: bool) -> None:
    """Success rate, mean, sigma, Cp and Cpk (4.1, 4.2) per KPI over the recorded runs.

    Runs still in progress are not counted (the report says how many there are); the
    console's Sequences screen shows the same report (key v).

    \b
    Example:
      cell run headlight_x07 --autonomy full --repeat 40
      cell kpi report --behaviour headlight_x07 --plot kpi.png
    """
    report = kpi_report(open_store(home), behaviour=behaviour, last=last)
    rep = report.rate
    panels = plot_kpis(rep.kpis, Path(plot)) if plot else 0
    data = report.to_dict()
    if plot:
        data["plot"] = {"file": plot, "panels": panels}

    def human() -> None:
        for line in report_lines(report, table=lambda columns, rows: table_lines(
                columns, rows, keys=1, width=terminal_width())):
            click.echo(line)
        for k in rep.kpis if hist else ():
            rows = histogram_lines(k, width=HIST_WIDTH, height=HIST_HEIGHT)
            if rows:
                click.echo("")
                click.echo("\n".join(rows))
        if plot:
            click.echo(f"plot: {plot} ({panels} panel{'s' if panels != 1 else ''})")

    emit(data, as_json, human)
