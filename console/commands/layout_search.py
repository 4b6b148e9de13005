"""``cell layout search`` and ``cell layout example search``: layout search in simulation (3.2.2).

Exit codes: 0 the search ran (some placements may have failed: they are results), 1 no
placement succeeded, 2 bad input. Progress (one line per placement) goes to stderr.
"""

from __future__ import annotations

import sys
from typing import Any

import click

from ._common import data_command, emit, or_dash

NO_PLACEMENT = 1


def _print(doc: dict[str, Any]) -> None:
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    from console.composition.search import failure_legend, heat_map_text

    con = Console()
    table = Table(title=f"layout search {doc['search']}: {doc['sequence']}, moving "
                        f"{doc['component']} ({doc['pool']}, {doc['workers']} workers, "
                        f"{doc['wall']:.1f} s)")
    for col in ("#", "dx [m]", "dy [m]", "ok", "cycle time [s]", "E (3.24) [Nm]", "reason"):
        table.add_column(col)
    for r in doc["rows"]:
        table.add_row(str(r["index"]), f"{r['offset'][0]:+.3f}", f"{r['offset'][1]:+.3f}",
                      "yes" if r["ok"] else "[red]no[/red]",
                      or_dash(r["cycle_time"] if r["ok"] else None, ".2f"),
                      or_dash(r["torque_sum"] if r["ok"] else None, ".0f"),
                      escape(r["reason"][:60]))
    con.print(table)
    for key, label in (("cycle_time", "cycle time [s]"), ("torque_sum", "total sum of torques")):
        grid = heat_map_text(doc, key)
        con.print(f"{label} (rows: y offset, top = largest; x = failed)")
        for row in grid:
            con.print(" ".join(f"[on {c}] {t:>9} [/]" if c not in ("red", "default")
                               else f"[bold red] {t:>9} [/]" for t, c in row))
    for line in failure_legend(doc, width=300):
        con.print(f"[red]x[/red] {escape(line)}")
    best, imp = doc["best"], doc["improvement"]
    if best is None:
        con.print("[red]no placement succeeded[/red]")
        return
    con.print(f"best placement: offset ({best['offset'][0]:+.3f}, {best['offset'][1]:+.3f}) m, "
              f"cycle time {best['cycle_time']:.2f} s, E {best['torque_sum']:.0f} N m")
    if imp is not None:
        con.print(f"improvement over the current placement: {imp['cycle_time']:.2f} s "
                  f"({imp['cycle_time_percent']:.1f} %), E {imp['torque_sum']:.0f} N m "
                  f"({imp['torque_sum_percent']:.1f} %)")


@click.command("search")
@click.argument("search_file", type=click.Path(dir_okay=False))
@click.option("--cluster", default=None, metavar="ADDRESS",
              help="Run on Ray: 'local' (a private 2-CPU Ray) or a Ray address; default: "
                   "local processes ($CELL_CLUSTER).", envvar="CELL_CLUSTER")
@click.option("--workers", type=click.IntRange(min=1), default=None,
              help="Local worker processes (default: CPUs).")
@click.option("--plot", "plot", type=click.Path(dir_okay=False, writable=True), default=None,
              help="Write the heat maps (Fig. 3.5) to this PNG.")
@click.option("--submit", is_flag=True,
              help="Queue as a background job (kind layout_search) for `cell worker`.")
@data_command
def search(search_file: str, cluster: str | None, workers: int | None, plot: str | None,
           submit: bool, home: str | None, as_json: bool) -> None:
    """Move a component over a grid of placements, simulate SEARCH_FILE's sequence at each,
    compare cycle time and the total sum of torques (thesis 3.2.2, (3.24))."""
    from console.composition import search as comp
    from engine.operations.layout_jobs import LAYOUT_SEARCH

    spec = comp.load_search(search_file)
    if submit:
        from .jobs import _queue, submitted

        queue = _queue(home)
        submitted(queue, queue.submit(LAYOUT_SEARCH, comp.search_params(spec, cluster, workers),
                                      label=spec.name), as_json)
        return
    n = len(spec.offsets)

    def progress(r: Any) -> None:
        v = r.value if r.ok else {}
        state = "ok" if v.get("ok") else f"failed: {v.get('reason') or r.error}"
        click.echo(f"placement {r.index + 1}/{n} {spec.offsets[r.index]}: {state}", err=True)

    pool = comp.search_pool(cluster, workers)
    try:
        doc = comp.run_search(spec, pool, on_result=progress)
    finally:
        pool.close()
    if plot:
        doc["plot"] = str(comp.heat_map_png(doc, plot))
    emit(doc, as_json, lambda: _print(doc))
    if doc["best"] is None:
        sys.exit(NO_PLACEMENT)


@click.command("search")
def example_search() -> None:
    """A small layout search: 3 x 3 tool-rack placements, fastening a screw (screw_side)."""
    from console.composition.search import EXAMPLE_SEARCH

    click.echo(EXAMPLE_SEARCH, nl=False)
