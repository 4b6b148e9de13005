"""The ``cell`` command line: the top-level click group and the error policy.

Command groups live in their own modules under :mod:`console.commands` and are registered
here. Errors from the libraries become one line on stderr and an exit code (see
:data:`EXIT_CODES`); tracebacks are for bugs only.
"""

from __future__ import annotations

import sys

import click

from engine.errors import EngineError
from skills.errors import SkillsError

from .commands._common import show_error
from .commands.behaviours import register as register_behaviours
from .commands.demo import demo
from .commands.jobs import jobs, layout_submit, worker
from .commands.kpi import kpi
from .commands.layout import example, layout
from .commands.layout_multi import batch, multistart
from .commands.layout_search import example_search, search
from .commands.recover import recover
from .commands.server import server
from .commands.sim import init, sim
from .commands.skills import skills

#: Exit codes of every ``cell`` command.
EXIT_CODES = {
    "ok": 0,
    "error": 1,
    "bad_input": 2,
    "not_found": 3,
    "conflict": 4,
    "busy": 5,
}


@click.group(context_settings={"help_option_names": ["-h", "--help"]},
             invoke_without_command=True)
@click.version_option(package_name="adaptive-cell")
@click.pass_context
def cell(ctx: click.Context) -> None:
    """Operator console and runtime for the adaptive robot assembly cell.

    Without a command, opens the console (Teach, Skills, Sequences, Jobs, Cell) on the
    workspace's cell ($CELL_HOME or ~/.local/share/adaptive-cell).

    \b
    Exit codes: 0 ok, 1 error, 2 bad input or usage, 3 not found, 4 conflict, 5 busy.
    """
    if ctx.invoked_subcommand is None:
        if not (sys.stdin.isatty() and sys.stdout.isatty()):
            raise SystemExit("cell: the console needs a terminal (over SSH: ssh -t HOST cell); "
                             "without one use the subcommands, see `cell --help`")
        from .composition.tui import build_app

        build_app().run()


cell.add_command(demo)
cell.add_command(layout)
cell.add_command(skills)
cell.add_command(init)
cell.add_command(sim)
register_behaviours(cell)
cell.add_command(jobs)
cell.add_command(kpi)
cell.add_command(worker)
cell.add_command(server)
cell.add_command(recover)
layout.add_command(layout_submit)
layout.add_command(search)
layout.add_command(multistart)
layout.add_command(batch)
example.add_command(example_search)


def main() -> None:
    """Entry point of the ``cell`` console script."""
    try:
        cell.main(standalone_mode=False)
    except click.exceptions.Abort:
        click.echo("Aborted.", err=True)
        sys.exit(130)
    except click.ClickException as exc:
        if isinstance(exc, click.UsageError) and "--json" in sys.argv[1:]:
            show_error(exc.format_message(), "bad_input", exc.exit_code, as_json=True)
        else:
            exc.show()
        sys.exit(exc.exit_code)
    except SkillsError as exc:
        click.echo(f"error: {exc}", err=True)
        sys.exit(EXIT_CODES["bad_input"])
    except EngineError as exc:
        click.echo(f"error: {exc}", err=True)
        sys.exit(EXIT_CODES.get(exc.kind, 1))
    sys.exit(0)
