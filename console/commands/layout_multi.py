"""``cell layout multistart`` and ``cell layout batch``: layout optimisation on the task pool.

* ``multistart PROBLEM.yaml``: best of K starts (thesis 3.1/4.2), one pool task per start; the
  start points and the choice of the best are those of ``cell layout solve`` with the same seed.
* ``batch PROBLEM.yaml...``: one pool task per problem, each the full ``cell layout solve``.

The pool (:func:`engine.parallel.make_pool`) is local spawned processes, or Ray with
``--cluster local|ADDRESS`` (``$CELL_CLUSTER``). ``--submit`` queues the run as a job instead
(kinds ``layout_multistart`` / ``layout_batch``) for ``cell worker``; the job's parameters keep
``--cluster`` and ``--workers``, so the worker runs it on the same pool.

Exit codes: 0 a valid layout (batch: for every problem), 1 none (batch: for some problem),
2 bad input. Progress (one line per finished start or problem) goes to stderr.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

import click

from ._common import check_output, data_command, emit, note, or_dash

#: Exit code when no start (multistart) or not every problem (batch) gave a valid layout.
NO_VALID_LAYOUT = 1

_CLUSTER_HELP = ("Run on Ray: 'local' (a private 2-CPU Ray on this machine) or a Ray address "
                 "('auto', 'ray://head:10001'); needs adaptive-cell[cluster]. Default: local "
                 "processes. Env: $CELL_CLUSTER. Stored in the job with --submit.")
_WORKERS_HELP = ("Local worker processes (default: CPUs; with --cluster, Ray schedules on "
                 "the cluster's CPUs); stored in the job with --submit.")
_SUBMIT_HELP = ("Queue as a background job for `cell worker` and print its id (the run "
                "survives the end of the SSH session); follow it with `cell jobs watch ID`, "
                "fetch it with `cell jobs result ID`.")


def _run_line(prefix: str, v: dict[str, Any]) -> str:
    return (f"{prefix}: {v.get('status')}, objective {or_dash(v.get('objective'), '.6g')}, "
            f"violation {or_dash(v.get('max_violation'), '.1e')}, "
            f"{or_dash(v.get('seconds'), '.2f')} s")


# -- cell layout multistart -------------------------------------------------------------------
def _print_multistart(doc: dict[str, Any]) -> None:
    from rich.console import Console
    from rich.table import Table

    con = Console()
    table = Table(title=f"layout multi-start {doc['problem']}: {doc['starts']} starts "
                        f"({doc['pool']}, {doc['workers']} workers, {doc['wall']:.1f} s)")
    for col in ("start", "best", "status", "it", "objective", "violation", "s", "valid"):
        table.add_column(col)
    for r in doc["runs"]:
        table.add_row(str(r["start"] + 1), "*" if r["start"] == doc["best_start"] else "",
                      str(r["status"]).replace("Solve_", "")[:40],
                      or_dash(r.get("iterations"), "d"),
                      or_dash(r.get("objective"), ".6g"), or_dash(r.get("max_violation"), ".1e"),
                      or_dash(r.get("seconds"), ".2f"),
                      "yes" if r["valid"] else "[red]no[/red]")
    con.print(table)
    limit = doc.get("time_limit")
    if doc["status"] == "time_limit" and isinstance(limit, dict):
        con.print(f"stopped at the time limit of {limit['seconds']:g} s after "
                  f"{limit['starts_done']}/{limit['starts']} start(s); "
                  + ("keeping the best valid start so far" if limit["best_valid"]
                     else "no valid start so far")
                  + "; raise solver.time_limit or --time-limit for more", highlight=False,
                  soft_wrap=True)
    if doc["best_start"] is None:
        con.print("[red]no start converged to a valid layout[/red]")
    else:
        n_valid = sum(bool(r["valid"]) for r in doc["runs"])
        con.print(f"best: start {doc['best_start'] + 1}, objective {doc['objective']:.6g} "
                  f"({n_valid}/{doc['starts']} starts valid)")
    if doc.get("out"):
        con.print(f"solution written to {doc['out']}")


@click.command("multistart")
@click.argument("problem", type=click.Path(dir_okay=False))
@click.option("--starts", type=int, default=None, metavar="K",
              help="Number of starts K >= 1 (best of K); default from the problem file.")
@click.option("--seed", type=int, default=None, metavar="N",
              help="Seed of the start-point rng; default from the problem file.")
@click.option("--cluster", default=None, metavar="ADDRESS", envvar="CELL_CLUSTER",
              help=_CLUSTER_HELP)
@click.option("--workers", type=int, default=None, help=_WORKERS_HELP)
@click.option("--submit", is_flag=True, help=_SUBMIT_HELP + " Job kind: layout_multistart.")
@click.option("--out", "out", type=click.Path(dir_okay=False, writable=True), default=None,
              metavar="SOLUTION.json",
              help="Write the best start as a solution file (the SOLUTION of "
                   "`cell layout check PROBLEM SOLUTION`).")
@click.option("--time-limit", "time_limit", type=float, default=None, metavar="SECONDS",
              help="Wall-clock limit of the whole multi-start (default: solver.time_limit of "
                   "the problem, else 600 s); at the limit running starts stop, the others are "
                   "not started, the best valid start so far is kept, status time_limit.")
@data_command
def multistart(problem: str, starts: int | None, seed: int | None, cluster: str | None,
               workers: int | None, submit: bool, out: str | None, time_limit: float | None,
               home: str | None, as_json: bool) -> None:
    """Best of K starts of PROBLEM (YAML) in parallel, one task per start (thesis 3.1, 4.2).

    Start 1 is the thesis's guess, starts 2..K perturb it with one rng seeded by --seed:
    the same K points, and the same best start (least objective among the valid ones), as
    `cell layout solve PROBLEM --starts K --seed N`. Problems with collision constraints
    (3.22) are refused: use `cell layout batch PROBLEM` or `cell layout solve PROBLEM`.

    \b
    Prints one line per finished start on stderr (start k/K: status, objective, violation,
    seconds), then a table, or with --json: status,
    best_start (0-based index into runs), objective, x, runs, solution (the best start's
    layout, as --out writes it), pool, workers, wall; and time_limit when the limit
    was reached.
    Exit codes: 0 a valid layout, 1 no valid start or the time limit reached (the best
    valid start so far is kept), 2 bad input.
    """
    from console.composition import layout as comp
    from engine.operations.layout_jobs import LAYOUT_MULTISTART

    check_output(out, "--out")
    params, label = comp.multistart_params(problem, starts=starts, seed=seed, cluster=cluster,
                                           workers=workers, time_limit=time_limit)
    if submit:
        from .jobs import _queue, submitted

        queue = _queue(home)
        submitted(queue, queue.submit(LAYOUT_MULTISTART, params, label=label), as_json)
        return
    k = int(params["starts"])

    def progress(r: Any) -> None:
        if r.ok and r.value.get("status") == comp.NOT_STARTED:
            return                      # after the time limit: one line says how many
        if r.ok:
            note(_run_line(f"start {r.index + 1}/{k}", r.value))
        else:
            note(f"start {r.index + 1}/{k}: failed: {r.error}")

    from engine.parallel import make_pool

    pool = make_pool(cluster, workers)
    t0 = time.perf_counter()
    try:
        doc = comp.multistart(params, pool, on_result=progress)
    finally:
        pool.close()
    doc.update(problem=label, pool=pool.name, workers=pool.n_workers,
               wall=time.perf_counter() - t0, out=None)
    if out:
        if doc["solution"] is None:
            note(f"no valid start: {out} not written")
        else:
            Path(out).write_text(comp.solution_json(doc["solution"]) + "\n", encoding="utf-8")
            doc["out"] = out
    emit(doc, as_json, lambda: _print_multistart(doc))
    if doc["status"] != "optimal":
        sys.exit(NO_VALID_LAYOUT)


# -- cell layout batch ------------------------------------------------------------------------
def _valid(result: dict[str, Any]) -> bool:
    return bool(result.get("status") == "optimal"
                and (result.get("max_violation") or 0.0) <= 1e-8)


def _out_names(labels: list[str]) -> list[str]:
    """``<stem>.solution.json`` per problem; repeated stems get ``-2``, ``-3`` ..."""
    names: list[str] = []
    seen: dict[str, int] = {}
    for label in labels:
        stem = Path(label).stem
        seen[stem] = seen.get(stem, 0) + 1
        names.append(f"{stem}.solution.json" if seen[stem] == 1
                     else f"{stem}-{seen[stem]}.solution.json")
    return names


def _print_batch(doc: dict[str, Any]) -> None:
    from rich.console import Console
    from rich.table import Table

    con = Console()
    table = Table(title=f"layout batch: {doc['problems']} problems ({doc['pool']}, "
                        f"{doc['workers']} workers, {doc['wall']:.1f} s)")
    for col in ("#", "problem", "status", "objective", "violation", "it", "s", "valid"):
        if col == "problem":           # the name is the key: never cut (other columns wrap)
            table.add_column(col, no_wrap=True, overflow="fold",
                             min_width=max([len(col), *(len(n) for n in doc["names"])]))
        else:
            table.add_column(col, overflow="fold")
    for i, (name, r) in enumerate(zip(doc["names"], doc["results"], strict=True)):
        if "error" in r:
            table.add_row(str(i + 1), name, f"[red]{r['error'][:50]}[/red]", "-", "-", "-", "-",
                          "[red]no[/red]")
            continue
        table.add_row(str(i + 1), name, str(r["status"]), or_dash(r.get("objective"), ".6g"),
                      or_dash(r.get("max_violation"), ".1e"), or_dash(r.get("iterations"), "d"),
                      or_dash(r.get("solve_seconds"), ".2f"),
                      "yes" if _valid(r) else "[red]no[/red]")
    con.print(table)
    for name, f in zip(doc["names"], doc["files"], strict=True):
        if f:
            con.print(f"{name}: solution written to {f}")
    con.print(f"{doc['valid']}/{doc['problems']} problems with a valid layout")


@click.command("batch")
@click.argument("problems", nargs=-1, type=click.Path(dir_okay=False))
@click.option("--starts", type=int, default=None, metavar="K",
              help="Starts K >= 1 per problem; default from each problem file.")
@click.option("--seed", type=int, default=None, metavar="N",
              help="Seed of each problem's multi-start rng; default from each problem file.")
@click.option("--cluster", default=None, metavar="ADDRESS", envvar="CELL_CLUSTER",
              help=_CLUSTER_HELP)
@click.option("--workers", type=int, default=None, help=_WORKERS_HELP)
@click.option("--submit", is_flag=True, help=_SUBMIT_HELP + " Job kind: layout_batch.")
@click.option("--out-dir", "out_dir", type=click.Path(file_okay=False, writable=True),
              default=None, metavar="DIR",
              help="Write each problem's solution to DIR/<problem>.solution.json.")
@data_command
def batch(problems: tuple[str, ...], starts: int | None, seed: int | None,
          cluster: str | None, workers: int | None, submit: bool, out_dir: str | None,
          home: str | None, as_json: bool) -> None:
    """Solve several layout PROBLEMS (YAML) in parallel, one task per problem.

    Each task is what `cell layout solve PROBLEM` does (best of K starts, serially,
    with the collision rounds (3.22) when the problem has collision constraints), so batches
    suit many product families, or problems with collisions.

    \b
    Prints one line per finished problem on stderr, then a table (or --json: problems,
    results[i] = the solution mapping or {"error": ...}, names, files, pool).
    Exit codes: 0 a valid layout for every problem, 1 not for some, 2 bad input.
    """
    from console.composition import layout as comp
    from engine.operations.layout_jobs import LAYOUT_BATCH

    if out_dir and not submit:      # made (or refused) before the solves, not after them
        from engine.errors import BadInput

        try:
            Path(out_dir).mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise BadInput(f"--out-dir {out_dir}: cannot create the folder "
                           f"({exc.strerror or exc})") from None
        check_output(str(Path(out_dir) / "x.solution.json"), "--out-dir")
    params, label = comp.batch_params(list(problems), starts=starts, seed=seed,
                                      cluster=cluster, workers=workers)
    if submit:
        from .jobs import _queue, submitted

        queue = _queue(home)
        submitted(queue, queue.submit(LAYOUT_BATCH, params, label=label), as_json)
        return
    names = [Path(p).name for p in problems]
    n = len(names)

    def progress(r: Any) -> None:
        prefix = f"problem {r.index + 1}/{n} {names[r.index]}"
        if r.ok:
            v = r.value
            note(_run_line(prefix, {**v, "seconds": v.get("solve_seconds")}))
        else:
            note(f"{prefix}: failed: {r.error}")

    from engine.parallel import make_pool

    pool = make_pool(cluster, workers)
    t0 = time.perf_counter()
    try:
        doc = comp.solve_batch(params, pool, on_result=progress)
    finally:
        pool.close()
    files: list[str | None] = [None] * n
    if out_dir:
        folder = Path(out_dir)
        for i, (fname, r) in enumerate(zip(_out_names(names), doc["results"], strict=True)):
            if "error" not in r:
                path = folder / fname
                path.write_text(comp.solution_json(r) + "\n", encoding="utf-8")
                files[i] = str(path)
    valid = sum(_valid(r) for r in doc["results"])
    doc.update(names=names, files=files, valid=valid, pool=pool.name,
               workers=pool.n_workers, wall=time.perf_counter() - t0)
    emit(doc, as_json, lambda: _print_batch(doc))
    if valid < n:
        sys.exit(NO_VALID_LAYOUT)
