"""``cell recover``: bring the cell back to its safe state after any interruption."""

from __future__ import annotations

import sys

import click

from engine.operations.recover import SAFE_STATE, recover_here, survey_cell
from engine.operations.runs import CellSource

from ..composition.cells import CELL_KINDS, CellKind, close_cell, keep_cell, make_cell
from ._common import CommandError, data_command, emit, note, open_store, workspace


@click.command("recover")
@click.option("--dry-run", "dry_run", is_flag=True,
              help="Only say what is not safe and what would be done.")
@click.option("--yes", "-y", "yes", is_flag=True, help="Do it without asking.")
@click.option("--cell", "cell_kind", type=click.Choice(CELL_KINDS), default="sim",
              show_default=True, help="The simulated cell (or the cell server's) or the "
              "scripted fake cell.")
@data_command
def recover(dry_run: bool, yes: bool, cell_kind: str, home: str | None, as_json: bool) -> None:
    """Bring the cell to its safe state from whatever a preempt, abort, fault or killed
    process left: nothing latched (a passive part is braked where it is first), tools in
    their rack slots, everything braked, the hexapod top plates at a pose of the installed
    layout (planned from where they are), the rail at a station, the arm at rest.

    It first says what it found and what it will do, then asks (unless --yes). It runs as
    the built-in behaviour `recover`: refused while a run holds the cell, journalled (`cell
    runs ls`), and it can be preempted; run it again to continue. Where a person must act
    (a tool that is neither on the flange nor in its slot), it says exactly what.
    """
    ws = workspace(home)
    store = open_store(home)
    kind: CellKind = cell_kind  # type: ignore[assignment]
    cell = make_cell(kind, ws.root, note)
    try:
        found = survey_cell(cell)
        if dry_run or found.safe:
            emit({"ran": False, **found.to_dict()}, as_json,
                 lambda: click.echo("\n".join(found.lines())))
            return
        if not as_json:
            click.echo("The cell is not in its safe state. Recovery will:")
            click.echo("\n".join(found.lines()))
        if not yes:
            if not sys.stdin.isatty():
                raise CommandError("recovery moves the robot: confirm with --yes (nothing "
                                   "was moved)", kind="bad_input", as_json=as_json)
            click.confirm("Go ahead (the robot moves)?", abort=True, err=True)
        report = recover_here(store=store, cells=CellSource(open=lambda: cell),
                              note=None if as_json else note)
        keep_cell(kind, cell, ws.root)
        after = survey_cell(cell)
    finally:
        close_cell(cell)
    last = report.last
    emit({"ran": True, "run": last.run, "status": last.status, "outcome": last.outcome,
          "safe": after.safe, "before": found.to_dict(), "after": after.to_dict()}, as_json,
         lambda: click.echo(f"{last.run} {last.status} {last.outcome}: " + (
             f"the cell is in its safe state ({SAFE_STATE})" if after.safe else
             "still not safe:\n" + "\n".join(after.lines()))))
    if not after.safe:
        person = "; ".join(f.person for f in after.person)
        raise CommandError((f"a person must act: {person}" if person else
                            f"recovery ended {last.status} {last.outcome or ''}".strip()
                            + f" ({report.failure or 'the cell is not safe yet'}); see `cell "
                            f"runs show {last.run}`, then run `cell recover` again"),
                           as_json=as_json)
