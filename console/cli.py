"""The ``cell`` command line: the top-level click group and the error policy.

Command groups live in their own modules under :mod:`console.commands`; :data:`COMMANDS`
names each with its one-line help and a function that imports it, so that ``cell --help``
and a command import only the modules that command uses (see
:class:`~console.commands.LazyGroup`). Errors from the libraries become one line on stderr
and an exit code (see :data:`EXIT_CODES`); tracebacks are for bugs only.
"""

from __future__ import annotations

import functools
import sys

import click

from engine.errors import EngineError
from skills.errors import SkillsError

from .commands import LazyCommand, LazyGroup

#: Exit codes of every ``cell`` command.
EXIT_CODES = {
    "ok": 0,
    "error": 1,
    "bad_input": 2,
    "not_found": 3,
    "conflict": 4,
    "busy": 5,
}


def _behaviours() -> click.Command:
    from .commands.behaviours import behaviours

    return behaviours


def _check() -> click.Command:
    from .commands.behaviours import check

    return check


def _graph() -> click.Command:
    from .commands.behaviours import graph

    return graph


def _run() -> click.Command:
    from .commands.behaviours import run

    return run


def _runs() -> click.Command:
    from .commands.behaviours import runs

    return runs


def _demo() -> click.Command:
    from .commands.demo import demo

    return demo


def _init() -> click.Command:
    from .commands.sim import init

    return init


def _sim() -> click.Command:
    from .commands.sim import sim

    return sim


def _jobs() -> click.Command:
    from .commands.jobs import jobs

    return jobs


def _worker() -> click.Command:
    from .commands.jobs import worker

    return worker


def _kpi() -> click.Command:
    from .commands.kpi import kpi

    return kpi


@functools.cache
def _layout() -> click.Command:
    """``cell layout`` with the subcommands kept in other modules (submit, search,
    multistart, batch, example search)."""
    from .commands.jobs import layout_submit
    from .commands.layout import example, layout
    from .commands.layout_multi import batch, multistart
    from .commands.layout_search import example_search, search

    for cmd in (layout_submit, search, multistart, batch):
        layout.add_command(cmd)
    example.add_command(example_search)
    return layout


def _recover() -> click.Command:
    from .commands.recover import recover

    return recover


def _server() -> click.Command:
    from .commands.server import server

    return server


def _fit() -> click.Command:
    from .commands.skills_motion import fit_command

    return fit_command


def _learn() -> click.Command:
    from .commands.skills_motion import learn_command

    return learn_command


def _generalize() -> click.Command:
    from .commands.skills_motion import generalize_command

    return generalize_command


def _rollout() -> click.Command:
    from .commands.skills_motion import rollout_command

    return rollout_command


def _plot() -> click.Command:
    from .commands.skills_motion import plot_command

    return plot_command


#: The commands of ``cell skills`` that teach and use motions (and import the skill maths).
SKILLS_MOTION_COMMANDS: dict[str, LazyCommand] = {
    "fit": LazyCommand("Fit a skill to a demonstration CSV (t,q1..qn or t,x,y,z,qw,qx,qy,qz) "
                       "and store it.", _fit),
    "learn": LazyCommand("Learn a skill family from demonstrations with query points "
                         "(3.3.5).", _learn),
    "generalize": LazyCommand("Generalise FAMILY to a new query: `generalize FAMILY --query v1 "
                              "v2 ... [--as NAME]`.", _generalize),
    "rollout": LazyCommand("Reproduce a skill's motion at a constant time step and write it as "
                           "CSV.", _rollout),
    "plot": LazyCommand("Plot demonstration vs reproduction (and the speed profile of an "
                        "AL-DMP) to a PNG.", _plot),
}


@functools.cache
def _skills() -> click.Command:
    """``cell skills`` with the motion commands (:mod:`console.commands.skills_motion`)
    loaded when used: listing the store does not import the skill maths."""
    from .commands.skills import skills

    skills.lazy.update(SKILLS_MOTION_COMMANDS)
    return skills


#: Every command of ``cell``: name -> first paragraph of its help, loader.
COMMANDS: dict[str, LazyCommand] = {
    "behaviours": LazyCommand("The workspace's behaviour files (<workspace>/behaviours/).",
                              _behaviours),
    "check": LazyCommand("Validate a behaviour FILE (or NAME) before anything moves: structure, "
                         "outcomes, reachability, cycles, skills in the store, devices and "
                         "components in the cell.", _check),
    "demo": LazyCommand("Teach a reach five times, generalise it to a new goal and print the "
                        "results.", _demo),
    "graph": LazyCommand("Print a Mermaid stateDiagram-v2 of behaviour NAME.", _graph),
    "init": LazyCommand("Write the default simulated cell (cell.yaml) into the workspace and "
                        "reset its state.", _init),
    "jobs": LazyCommand("Background jobs: list, show, watch, cancel, results.", _jobs),
    "kpi": LazyCommand("Key performance indicators of the recorded runs (Run@Rate, thesis "
                       "4.1.3).", _kpi),
    "layout": LazyCommand("Fixture layout of passive hexapods: solve, check, plan and "
                          "examples.", _layout),
    "recover": LazyCommand("Bring the cell to its safe state from whatever a preempt, abort, "
                           "fault or killed process left: nothing latched (a passive part is "
                           "braked where it is first), tools in their rack slots, everything "
                           "braked, the hexapod top plates at a pose of the installed layout "
                           "(planned from where they are), the rail at a station, the arm at "
                           "rest.", _recover),
    "run": LazyCommand("Run behaviour NAME on the cell (validated first; refused while another "
                       "run holds it).", _run),
    "runs": LazyCommand("List, show and supervise runs (pause, resume, preempt, abort, force, "
                        "confirm).", _runs),
    "server": LazyCommand("Start, stop or inspect the workspace's cell server.", _server),
    "sim": LazyCommand("The simulated cell of the workspace (PyBullet, DIRECT mode).", _sim),
    "skills": LazyCommand("Named, versioned robot skills in the cell workspace.", _skills),
    "worker": LazyCommand("Run queued jobs (layout optimisation) until stopped; log on stderr.",
                          _worker),
}


@click.group(cls=LazyGroup, lazy=COMMANDS,
             context_settings={"help_option_names": ["-h", "--help"]},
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


def main() -> None:
    """Entry point of the ``cell`` console script."""
    try:
        cell.main(standalone_mode=False)
    except click.exceptions.Abort:
        click.echo("Aborted.", err=True)
        sys.exit(130)
    except click.ClickException as exc:
        if isinstance(exc, click.UsageError) and "--json" in sys.argv[1:]:
            from .commands._common import show_error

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
