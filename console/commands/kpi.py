"""``cell kpi report``: Run@Rate statistics of the recorded KPIs (thesis 4.1.3, Table 4.4).

Reads the run journals of the workspace (``cell run NAME --repeat N`` makes them) and prints,
per KPI, the success rate, mean, sigma, Cp (4.1) and Cpk (4.2) against its LSL/USL, plus the run
success rate and cycle times. ``--plot FILE.png`` draws one histogram per measured KPI with the
fitted Gaussian and the limits, like Fig. 4.3; ``--hist`` prints them as text.
"""

from __future__ import annotations

from pathlib import Path

import click

from engine.errors import BadInput
from engine.kpi import (
    CPK_REQUIRED,
    KpiStats,
    RunAtRate,
    gaussian_density,
    run_at_rate,
    run_samples,
)

from ._common import data_command, emit, open_store


def _num(v: float | None, digits: int = 3) -> str:
    if v is None:
        return "n/a"
    return f"{v:.{digits}f}" if abs(v) < 1e5 else f"{v:.2e}"


def _limit(v: float | None) -> str:
    return "/" if v is None else f"{v:g}"


def report_lines(rep: RunAtRate) -> list[str]:
    """The text report (one block per KPI, as the columns of Table 4.4)."""
    lines = [f"runs: {rep.runs} ({', '.join(rep.behaviours) or 'none'}), finished: "
             f"{rep.finished} ({_num(rep.run_success_rate, 1)} %)"]
    if rep.cycle_mean is not None:
        lines.append(f"cycle time [s]: mean {rep.cycle_mean:.1f}, sigma {_num(rep.cycle_std, 1)}"
                     f", min {_num(rep.cycle_min, 1)}, max {_num(rep.cycle_max, 1)}")
    if not rep.kpis:
        lines.append("no KPIs recorded (measure states write them; run a behaviour with "
                     "`cell run NAME --repeat N`)")
        return lines
    header = f"{'KPI':<28}{'n':>5}{'LSL':>9}{'USL':>9}{'target':>9}{'success %':>11}" \
             f"{'mean':>10}{'sigma':>9}{'Cp':>8}{'Cpk':>8}  {'Cpk >= ' + str(CPK_REQUIRED)}"
    lines += ["", header, "-" * len(header)]
    for k in rep.kpis:
        unit = f" [{k.unit}]" if k.unit else (" [OK/NOK]" if k.binary else "")
        verdict = {"confirmed": "yes", "not confirmed": "NO"}.get(k.verdict, "n/a")
        lines.append(f"{(k.name + unit)[:27]:<28}{k.n:>5}{_limit(k.lsl):>9}{_limit(k.usl):>9}"
                     f"{_limit(k.target):>9}{k.success_rate:>11.2f}{_num(k.mean):>10}"
                     f"{_num(k.std):>9}{_num(k.cp, 2):>8}{_num(k.cpk, 2):>8}  {verdict}")
    notes = [k for k in rep.kpis if k.capability_na and not k.binary]
    if notes:
        lines.append("")
        lines += [f"n/a {k.name}: {k.capability_na}" for k in notes]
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


def text_histogram(k: KpiStats, *, bins: int = 12, width: int = 40) -> list[str]:
    """Fig. 4.3 for the terminal: one row per bin from LSL to USL (widened to the data), ``#``
    for the measurements, ``*`` where the fitted Gaussian's expected count ends, and the rows
    holding LSL, USL and the target marked. Empty for binary or unmeasured KPIs."""
    import numpy as np

    if k.binary or not k.values:
        return []
    values = np.asarray(k.values, dtype=np.float64)
    lo = min([float(values.min())] + [v for v in (k.lsl,) if v is not None])
    hi = max([float(values.max())] + [v for v in (k.usl,) if v is not None])
    if hi <= lo:
        lo, hi = lo - 0.5, hi + 0.5
    edges = np.linspace(lo, hi, bins + 1)
    counts, _ = np.histogram(values, edges)
    expected = np.zeros(bins)
    if k.std and k.mean is not None:
        centres = 0.5 * (edges[:-1] + edges[1:])
        expected = gaussian_density(centres, k.mean, k.std) * (edges[1] - edges[0]) * k.n
    top = max(float(counts.max()), float(expected.max()), 1.0)
    unit = f" [{k.unit}]" if k.unit else ""
    out = [f"{k.name}{unit}: mu {_num(k.mean)}, sigma {_num(k.std)}, Cp {_num(k.cp, 2)}, "
           f"Cpk {_num(k.cpk, 2)} ({k.verdict}); # measured, * fitted Gaussian"]
    for i in range(bins):
        a, b = float(edges[i]), float(edges[i + 1])
        bar = list("#" * int(round(width * counts[i] / top)))
        g = int(round(width * expected[i] / top))
        bar += [" "] * (width + 1 - len(bar))
        if g > 0:
            bar[g - 1] = "*"
        marks = [name for v, name in ((k.lsl, "LSL"), (k.target, "target"), (k.usl, "USL"))
                 if v is not None and (a <= v < b or (i == bins - 1 and v == b))]
        out.append(f"  {a:>9.3f} .. {b:<9.3f}|{''.join(bar).rstrip():<{width + 1}}"
                   f"{counts[i]:>4}  {' '.join(marks)}".rstrip())
    return out


def plot_kpis(kpis: list[KpiStats], path: Path) -> int:
    """Histograms of the measured KPIs with the fitted Gaussian, LSL/USL/target lines and
    mu, sigma, Cp, Cpk in the legend (Fig. 4.3).

    Returns the number of panels drawn (binary KPIs are not plotted).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    measured = [k for k in kpis if not k.binary and k.n > 0]
    if not measured:
        raise BadInput("nothing to plot: no measured (non-binary) KPI has values")
    fig, axes = plt.subplots(1, len(measured), figsize=(5.0 * len(measured), 3.6),
                             squeeze=False)
    for ax, k in zip(axes[0], measured, strict=True):
        values = np.asarray(k.values)
        ax.hist(values, bins=max(5, min(20, k.n // 2)), density=True, color="tab:blue",
                alpha=0.75, label=f"measurements (n = {k.n})")
        lo = min([values.min()] + [v for v in (k.lsl,) if v is not None])
        hi = max([values.max()] + [v for v in (k.usl,) if v is not None])
        pad = 0.1 * (hi - lo) if hi > lo else 1.0
        if k.std:
            x = np.linspace(lo - pad, hi + pad, 400)
            ax.plot(x, gaussian_density(x, float(k.mean or 0.0), k.std), color="tab:red",
                    label="fitted Gaussian")
        for v, name, style in ((k.lsl, "LSL", "--"), (k.usl, "USL", "--"),
                               (k.target, "target", ":")):
            if v is not None:
                ax.axvline(v, color="black", linestyle=style, linewidth=1.0,
                           label=f"{name} {v:g}")
        unit = f" {k.unit}" if k.unit else ""
        stats = (f"\u03bc = {_num(k.mean)}{unit}\n\u03c3 = {_num(k.std)}{unit}\n"
                 f"Cp = {_num(k.cp, 2)}\nCpk = {_num(k.cpk, 2)} ({k.verdict})")
        ax.plot([], [], " ", label=stats)            # the figures in the legend (Fig. 4.3)
        ax.set_xlim(lo - pad, hi + pad)
        ax.set_title(k.name, fontsize=10)
        ax.set_xlabel(f"{k.name} [{k.unit}]" if k.unit else k.name)
        ax.set_ylabel("probability density")
        ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return len(measured)


@click.group()
def kpi() -> None:
    """Key performance indicators of the recorded runs (Run@Rate, thesis 4.1.3)."""


@kpi.command("report")
@click.option("--behaviour", "behaviour", default=None, help="Only runs of this behaviour.")
@click.option("--last", type=click.IntRange(min=1), default=None,
              help="Only the most recent N runs.")
@click.option("--plot", "plot", type=click.Path(dir_okay=False), default=None,
              help="Write histograms like Fig. 4.3 to this PNG file.")
@click.option("--hist", is_flag=True, help="Also print Fig. 4.3 as text histograms.")
@data_command
def kpi_report(behaviour: str | None, last: int | None, plot: str | None, hist: bool,
               home: str | None, as_json: bool) -> None:
    """Success rate, mean, sigma, Cp and Cpk (4.1, 4.2) per KPI over the recorded runs.

    \b
    Example:
      cell run headlight_x07 --autonomy full --repeat 40
      cell kpi report --behaviour headlight_x07 --plot kpi.png
    """
    rep = run_at_rate(run_samples(open_store(home).db, behaviour=behaviour, last=last))
    panels = plot_kpis(rep.kpis, Path(plot)) if plot else 0
    data = rep.to_dict()
    if plot:
        data["plot"] = {"file": plot, "panels": panels}

    def human() -> None:
        for line in report_lines(rep):
            click.echo(line)
        for k in rep.kpis if hist else ():
            rows = text_histogram(k)
            if rows:
                click.echo("")
                click.echo("\n".join(rows))
        if plot:
            click.echo(f"plot: {plot} ({panels} panel{'s' if panels != 1 else ''})")

    emit(data, as_json, human)
