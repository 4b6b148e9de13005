"""``cell layout``: fixture layout optimisation for passive hexapods (thesis 3.1, 4.2).

Exit codes: 0 a valid layout / check passed / plan ok, 1 no valid layout (infeasible or
iteration limit; the JSON says which and why) / check failed / plan refused, 2 bad input (one
line naming the key and what is wrong). Progress goes to stderr, results to stdout.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any, NoReturn

import click

from console.composition import layout as comp
from engine.errors import BadInput
from engine.operations import layouts

from ._common import FIGURE_SUFFIXES, check_output, data_command, emit, open_store

_BAD_INPUT = 2


def _bad_input(exc: Exception) -> NoReturn:
    click.echo(f"error: {exc}", err=True)
    sys.exit(_BAD_INPUT)


def _load_problem(path: str) -> comp.LayoutProblem:
    try:
        return comp.load_problem(path)
    except (comp.LayoutError, comp.ShapeFileError) as exc:
        _bad_input(exc)


def _check_outputs(*outputs: tuple[str | None, str, tuple[str, ...] | None]) -> None:
    """Refuse unwritable output files before any work (exit 2, one line)."""
    try:
        for path, option, suffixes in outputs:
            check_output(path, option, suffixes)
    except BadInput as exc:
        _bad_input(exc)


def _load_solution(path: str) -> comp.LayoutSolution:
    try:
        return comp.load_solution(path)
    except comp.LayoutError as exc:
        _bad_input(exc)


def _progress(message: str) -> None:
    click.echo(f"[layout] {message}", err=True)


def _fmt(v: Any) -> str:
    return f"{v:+.4f}" if isinstance(v, float) else str(v)


def _summary(sol: comp.LayoutSolution) -> str:
    lines = [f"status: {sol.status} ({sol.solver_status}), objective {sol.objective:.6g}, "
             f"{sol.iterations} iterations, build {sol.build_seconds:.3f} s, solve "
             f"{sol.solve_seconds:.3f} s, max violation {sol.max_violation:.2e}"]
    limit = sol.extra.get("time_limit")
    if sol.status == "time_limit" and isinstance(limit, dict):
        lines.append(f"stopped at the time limit of {limit.get('seconds'):g} s after "
                     f"{limit.get('starts_done')}/{limit.get('starts')} start(s); below is the "
                     f"best layout found ({'valid' if limit.get('best_valid') else 'not valid'}"
                     "); raise solver.time_limit or --time-limit for more")
    lines.append("bases (world) [x, y, z, a, b, g]:")
    for name, b in zip(sol.hexapod_names, sol.bases, strict=True):
        lines.append(f"  {name:>8}  " + " ".join(_fmt(float(v)) for v in b))
    lines.append("workpieces (world) [x, y, z, a, b, g]:")
    for name, p in zip(sol.workpiece_names, sol.workpieces, strict=True):
        lines.append(f"  {name:>8}  " + " ".join(_fmt(float(v)) for v in p))
    lines.append("margins (smallest slack, m or rad): " + ", ".join(
        f"{k} {v:.4g}" for k, v in sol.margins.items()))
    if sol.min_clearance is not None:
        lines.append(f"min clearance (FCL): {sol.min_clearance * 1000:.2f} mm")
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for b in sol.binding:
        key = (str(b.get("hexapod") or ""), str(b.get("workpiece") or ""), str(b["limit"]))
        groups.setdefault(key, []).append(b)
    if groups:
        lines.append(f"binding ({len(sol.binding)} constraints; all in the JSON):")
    for (hexapod, workpiece, limit), entries in list(groups.items())[:12]:
        legs = sorted({int(e["leg"]) for e in entries if e.get("leg") is not None})
        where = f" legs {','.join(map(str, legs))}" if legs else ""
        excess = max(float(e.get("excess") or 0.0) for e in entries)
        lines.append(f"  {hexapod} {workpiece}{where}: {limit}"
                     + (f" (by up to {excess:.3g})" if excess > 0 else " (active bound)"))
    return "\n".join(lines)


@click.group()
def layout() -> None:
    """Fixture layout of passive hexapods: solve, check, plan and examples.

    \b
    Exit codes: 0 ok, 1 no valid layout / check failed / plan refused, 2 bad input.
    """


@layout.command()
@click.argument("problem", type=click.Path(dir_okay=False))
@click.option("--out", "out", type=click.Path(dir_okay=False, writable=True),
              help="Write the solution JSON here.")
@click.option("--json", "as_json", is_flag=True, help="Print the solution JSON on stdout.")
@click.option("--starts", type=click.IntRange(min=1), default=None,
              help="Number of starts K (best of K); default from the problem file.")
@click.option("--seed", type=click.IntRange(min=0), default=None,
              help="Seed of the multi-start rng; default from the problem file.")
@click.option("--plot", "plot", type=click.Path(dir_okay=False, writable=True),
              help="Write a figure of the layout (.png, .svg or .pdf; top and side views per "
                   "workpiece).")
@click.option("--time-limit", "time_limit", type=float, default=None, metavar="SECONDS",
              help="Wall-clock limit of the solve (default: solver.time_limit of the problem, "
                   "else 600 s); at the limit the best layout so far is kept, status "
                   "time_limit.")
def solve(problem: str, out: str | None, as_json: bool, starts: int | None, seed: int | None,
          plot: str | None, time_limit: float | None) -> None:
    """Optimise the layout of PROBLEM (YAML): exit 0 valid layout, 1 none (infeasible,
    iteration or time limit), 2 bad input."""
    _check_outputs((out, "--out", None), (plot, "--plot", FIGURE_SUFFIXES))
    prob = _load_problem(problem)
    try:
        comp.check_starts(starts)
        if time_limit is not None:
            prob = comp.with_time_limit(prob, time_limit)
        sol = comp.solve(prob, starts=starts, seed=seed, progress=_progress)
    except (comp.LayoutError, comp.ShapeFileError) as exc:
        _bad_input(exc)
    if out:
        Path(out).write_text(sol.to_json() + "\n")
        _progress(f"solution written to {out}")
    if plot:
        comp.plot_layout(prob, sol, Path(plot))
        _progress(f"plot written to {plot}")
    click.echo(sol.to_json() if as_json else _summary(sol))
    sys.exit(0 if sol.valid else 1)


@layout.command()
@click.argument("problem", type=click.Path(dir_okay=False))
@click.argument("solution", type=click.Path(dir_okay=False))
@click.option("--tol", type=float, default=1e-7, show_default=True,
              help="Accepted violation (m or rad).")
@click.option("--json", "as_json", is_flag=True, help="Print the report as JSON.")
def check(problem: str, solution: str, tol: float, as_json: bool) -> None:
    """Re-derive every top plate and margin of SOLUTION independently; exit 0 when valid."""
    if not 0.0 <= tol <= 1.0:
        _bad_input(ValueError(f"--tol: expected a tolerance within [0, 1] m or rad, got {tol}"))
    prob = _load_problem(problem)
    sol = _load_solution(solution)
    try:
        report = comp.check(prob, sol, tol)
    except (comp.LayoutError, comp.ShapeFileError) as exc:
        _bad_input(exc)
    if as_json:
        click.echo(json.dumps(report.to_dict(), indent=2))
    else:
        click.echo(f"{'valid' if report.valid else 'NOT valid'}: objective "
                   f"{report.objective:.6g}, max violation {report.max_violation:.2e}, "
                   f"top plates agree to {report.top_plate_error:.1e}")
        click.echo("margins: " + ", ".join(f"{k} {v:.4g}" for k, v in report.margins.items()))
        for line in report.problems:
            click.echo(f"  {line}")
        for v in report.violations[:10]:
            leg = "" if v.get("leg") is None else f" leg {v['leg']}"
            click.echo(f"  violated: {v['hexapod']} {v.get('workpiece') or ''}{leg} "
                       f"{v['limit']} by {v['excess']:.3g}")
    sys.exit(0 if report.valid else 1)


@layout.command()
@click.argument("problem", type=click.Path(dir_okay=False))
@click.argument("solution", type=click.Path(dir_okay=False))
@click.option("--from", "from_", required=True, help="Workpiece A (current).")
@click.option("--to", "to", required=True, help="Workpiece B (next).")
@click.option("--json", "as_json", is_flag=True, help="Print the plan (trajectories) as JSON.")
@click.option("--plot", "plot", type=click.Path(dir_okay=False, writable=True),
              help="Write a PNG of the leg lengths along the paths (Fig. 3.4).")
def plan(problem: str, solution: str, from_: str, to: str, as_json: bool,
         plot: str | None) -> None:
    """Top-plate paths from workpiece A to B via T0 (3.23); exit 0 ok, 1 refused."""
    _check_outputs((plot, "--plot", FIGURE_SUFFIXES))
    prob = _load_problem(problem)
    sol = _load_solution(solution)
    try:
        result = comp.plan(prob, sol, from_, to)
    except ValueError as exc:
        _bad_input(exc)
    if plot:
        comp.plot_plan(prob, sol, result, Path(plot))
        _progress(f"plot written to {plot}")
    if as_json:
        click.echo(json.dumps(result.to_dict(), indent=2))
    else:
        click.echo(f"plan {from_} -> {to}: {result.status}")
        for hp in result.hexapods:
            chosen = hp.chosen.name if hp.chosen is not None else "none"
            direct = "stays inside" if hp.direct.valid else f"violates ({hp.direct.violation})"
            click.echo(f"  {hp.hexapod}: route {chosen}; direct path {direct}")
        if result.reason:
            click.echo(f"  refused: {result.reason}")
    sys.exit(0 if result.status == "ok" else 1)


@layout.group()
def example() -> None:
    """Print an example problem file (YAML) on stdout."""


@example.command()
@click.option("--workpieces", "-m", type=click.IntRange(min=1), default=3, show_default=True,
              help="Number of workpieces M.")
@click.option("--hexapods", "-n", type=click.IntRange(1, 6), default=4, show_default=True,
              help="Number of hexapods N (= arms per workpiece).")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True,
              help="Seed of the random arm choice.")
@click.option("--bases", type=click.Choice(["free", "planar"]), default="planar",
              show_default=True, help="planar: z = a = b = 0 locked (4.4).")
@click.option("--box", "box", type=float, default=None,
              help="Bases within |x|, |y| <= BOX (m) (4.5).")
@click.option("--min-base-distance", type=float, default=0.28, show_default=True,
              help="a_h of (3.18) (m); 0 leaves it out.")
def modular(workpieces: int, hexapods: int, seed: int, bases: str, box: float | None,
            min_base_distance: float) -> None:
    """The modular test workpiece of 4.2: hexagonal plate, arms a-f up or down."""
    most = comp.layout_limits().max_workpieces
    if workpieces > most:
        _bad_input(ValueError(f"--workpieces: expected at most {most:,}, got {workpieces:,}; "
                              "raise the limit with $CELL_LAYOUT_MAX_WORKPIECES if that is "
                              "meant"))
    if box is not None and not 0.0 < box <= comp.MAX_LENGTH:
        _bad_input(ValueError(f"--box: expected a half width within (0, {comp.MAX_LENGTH:g}] m, "
                              f"got {box}"))
    if not 0.0 <= min_base_distance <= comp.MAX_LENGTH:
        _bad_input(ValueError(f"--min-base-distance: expected a distance within [0, "
                              f"{comp.MAX_LENGTH:g}] m, got {min_base_distance}"))
    click.echo(comp.example_modular_yaml(
        workpieces, hexapods, seed=seed, bases=bases, base_box=box,
        min_base_distance=min_base_distance if min_base_distance > 0 else None), nl=False)


@example.command()
@click.option("--collisions/--no-collisions", default=True, show_default=True,
              help="Include the collision constraints (3.22), Delta = 1 mm.")
def headlights(collisions: bool) -> None:
    """Two headlight housings (X07, X82) on three hexapods (4.2.3)."""
    click.echo(comp.example_headlights_yaml(collisions=collisions), nl=False)


@layout.command()
@click.argument("job_id", metavar="JOB")
@data_command
def accept(job_id: str, home: str | None, as_json: bool) -> None:
    """Make the layout JOB found the cell's (a layout job, or a multi-start's best start).

    The layout is stored as a new version of the cell's accepted layout in the workspace's
    store (earlier versions are kept); cell.yaml is not changed. A running cell server builds
    the cell on it at once when the cell is idle, else when the current run ends (this says
    which); without a server the cell is built on it when it next starts. Exit codes: 0
    accepted, 2 the job holds no valid layout, 3 no such job or no result.
    """
    from ._common import workspace

    done = layouts.accept_and_apply(open_store(home), workspace(home).root, job_id)
    lay = done.layout
    emit({"accepted": {"version": lay.version, "job": lay.job, "kind": lay.kind,
                       "label": lay.label, "accepted_by": lay.accepted_by,
                       "accepted_at": lay.accepted_at},
          "applied": done.when, "message": done.message}, as_json,
         lambda: click.echo(done.message))
