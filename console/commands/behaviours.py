"""``cell check``, ``cell run``, ``cell runs ...``, ``cell graph`` and ``cell behaviours ls``:
behaviours (issue 6).

Behaviours are YAML files in ``<workspace>/behaviours/`` (format: :mod:`engine.behaviours.
schema`); ``NAME`` is a file name without ``.yaml`` or a path to a file. Progress of a run goes
to stderr; ``--json`` prints one document on stdout at the end.
"""

from __future__ import annotations

import sys
import textwrap
from typing import Any

import click

from engine.behaviours.graph import mermaid
from engine.behaviours.journal import list_runs, show_run
from engine.behaviours.operator import OperatorMode
from engine.behaviours.schema import AUTONOMY_LEVELS, Behaviour, BehaviourError
from engine.behaviours.validate import check as check_tree
from engine.operations.behaviours import BehaviourEntry, list_behaviours
from engine.operations.runs import (
    SEED_MAX,
    CellSource,
    RunRequest,
    load_behaviour,
    pairs_from_items,
    run_here,
    typed_params,
)
from engine.operations.runs_supervise import supervise

from ..composition.cells import CELL_KINDS, CellKind, close_cell, keep_cell, make_cell
from ._common import (
    CommandError,
    data_command,
    emit,
    handle_errors,
    home_option,
    json_option,
    note,
    open_store,
    print_table,
    workspace,
)
from ._table import terminal_width

FORMAT_HELP = """\b
Format (one behaviour per file):
  parameters: {NAME: {type: enum|number|bool|text|file, default: .., choices: [..]}}
  userdata:   {KEY: initial value}
  outcomes:   [finished, failed]        # the first one is success
  states:
    NAME: {type: STATE_TYPE | behaviour, args: {ARG: value | $param.NAME | $userdata.KEY},
           transitions: {OUTCOME: STATE | BEHAVIOUR_OUTCOME},
           autonomy: {OUTCOME: off|low|high|full}, retry_limit: N}
  STATE_TYPE: move_joint_pose, move_cartesian_pose, ptp_move, play_skill,
              gripper_open, gripper_close, exchange_fingertips, pick_tool,
              place_tool, tool_changer, screw, reconfigure_hexapods,
              move_rail, turn_table, taught_program, recover, wait, confirm,
              set_userdata, measure
"""


def _params(tree: Behaviour, items: tuple[str, ...]) -> dict[str, Any]:
    return typed_params(tree, dict(pairs_from_items(items, "--param")))


def _load(home: str | None, name: str) -> Behaviour:
    return load_behaviour(name, workspace(home).behaviours_dir)


def _cell_option(fn: Any) -> Any:
    return click.option("--cell", "cell_kind", type=click.Choice(CELL_KINDS), default="sim",
                        show_default=True, help="Run on the simulated cell or the scripted "
                        "fake cell (instant; for tests).")(fn)


@click.command("check", epilog=FORMAT_HELP)
@click.argument("file")
@click.option("--param", "params", multiple=True, metavar="K=V",
              help="Check with this parameter value (repeatable).")
@_cell_option
@home_option
@json_option
@handle_errors
def check(file: str, params: tuple[str, ...], cell_kind: str, home: str | None,
          as_json: bool) -> None:
    """Validate a behaviour FILE (or NAME) before anything moves: structure, outcomes,
    reachability, cycles, skills in the store, devices and components in the cell."""
    try:
        tree = _load(home, file)
        cell = make_cell(cell_kind, workspace(home).root, note)  # type: ignore[arg-type]
        try:
            problems = check_tree(tree, skills=_skills(home), cell=cell,
                                  params=_params(tree, params))
        finally:
            close_cell(cell)
    except BehaviourError as exc:
        problems = exc.problems
        tree = None
    if problems:
        if as_json:
            emit({"ok": False, "problems": [p.to_dict() for p in problems]}, True, lambda: None)
        else:
            for p in problems:
                click.echo(str(p), err=True)
        raise CommandError(f"{len(problems)} problem(s) in {file}; nothing was run",
                           kind="bad_input", as_json=as_json)
    assert tree is not None
    emit({"ok": True, "behaviour": tree.name, "file": str(tree.path),
          "states": len(tree.states), "includes": sorted(tree.subs)}, as_json,
         lambda: click.echo(f"{tree.path}: ok ({len(tree.states)} states"
                            + (f", includes {sorted(tree.subs)}" if tree.subs else "") + ")"))


def _skills(home: str | None) -> Any:
    from engine.behaviours.journal import StoreSkills
    return StoreSkills(open_store(home))


class _Progress:
    """One line on stderr per interesting journal entry; time since the run started."""

    def __init__(self) -> None:
        self.t0 = 0.0

    def __call__(self, entry: dict[str, Any]) -> None:
        kind = entry.get("kind")
        if kind == "run_started":
            self.t0 = float(entry.get("t", 0.0))
        t = f"[{float(entry.get('t', 0.0)) - self.t0:8.2f} s]"
        if kind == "transition":
            forced = " (forced)" if entry.get("forced") else ""
            note(f"{t} {entry['state']} --{entry['outcome']}--> {entry['to']}{forced}")
        elif kind == "run_started":
            seed = f", seed {entry['seed']}" if "seed" in entry else ""
            note(f"{t} run of {entry.get('behaviour')} (autonomy {entry.get('autonomy')}{seed})")
        elif kind in ("state_failed", "error"):
            note(f"{t} {kind}: {entry.get('state') or entry.get('where', '')}: "
                 f"{entry.get('error')}")
        elif kind == "kpi" and entry.get("reason"):
            note(f"{t} KPI {entry.get('name')} NOK: {entry['reason']}")
        elif kind == "operator":
            note(f"{t} operator {entry.get('user')}: {entry.get('action')} "
                 f"{entry.get('arg', '')} -> {entry.get('result')}")
        elif kind == "operator_request":
            note(f"{t} waiting for the operator [{entry.get('id')}]: {entry.get('message')}")
        elif kind == "skill_used":
            note(f"{t}   skill {entry.get('name')} v{entry.get('version')}")


@click.command("run", epilog=FORMAT_HELP)
@click.argument("name")
@click.option("--param", "params", multiple=True, metavar="K=V", help="Parameter value "
              "(repeatable).")
@click.option("--autonomy", type=click.Choice(AUTONOMY_LEVELS), default="high",
              show_default=True, help="Granted autonomy (FlexBE levels).")
@click.option("--start-at", "start_at", default=None, metavar="STATE",
              help="Start at this state (dotted inside sub-behaviours), e.g. after a fault.")
@click.option("--userdata", multiple=True, metavar="K=V", help="Userdata value (YAML "
              "scalar; repeatable), e.g. for --start-at.")
@click.option("--repeat", type=click.IntRange(1, 100000), default=1, show_default=True,
              help="Run N times (Run@Rate); stops at the first run that does not succeed.")
@click.option("--operator", "operator", type=click.Choice(["auto", "none", "terminal",
                                                           "store"]), default="auto",
              show_default=True, help="Who answers operator requests: auto = the terminal "
              "when there is one, else nobody (requests fail at once); store = `cell runs "
              "confirm` from another process.")
@click.option("--tick", type=click.FloatRange(0.0001, 1.0), default=0.01, show_default=True,
              help="Executor period [s of cell time].")
@click.option("--seed", type=click.IntRange(0, SEED_MAX), default=None,
              help="Seed of the simulated cell's tolerances and noise (cell.yaml variation:); "
              "the same seed reproduces a run. Default: a fresh seed, journalled in "
              "run_started (`cell runs show RUN`).")
@click.option("--launch", "launch_id", default=None, hidden=True,
              help="Launch this process was started for (the console's detached runs).")
@_cell_option
@data_command
def run(name: str, params: tuple[str, ...], autonomy: str, start_at: str | None,
        userdata: tuple[str, ...], repeat: int, operator: str, tick: float, seed: int | None,
        launch_id: str | None, cell_kind: str, home: str | None, as_json: bool) -> None:
    """Run behaviour NAME on the cell (validated first; refused while another run holds it)."""
    ws = workspace(home)
    store = open_store(home)
    mode: OperatorMode = ("terminal" if sys.stdin.isatty() and sys.stderr.isatty()
                          else "none") if operator == "auto" else operator  # type: ignore[assignment]
    request = RunRequest(name, params=dict(pairs_from_items(params, "--param")),
                         autonomy=autonomy, start_at=start_at,
                         userdata=dict(pairs_from_items(userdata, "--userdata")),
                         repeat=repeat, operator=mode, tick=tick, seed=seed)
    kind: CellKind = cell_kind  # type: ignore[assignment]
    cells = CellSource(open=lambda: make_cell(kind, ws.root, note),
                       keep=lambda cell: keep_cell(kind, cell, ws.root), close=close_cell)
    report = run_here(request, store=store, behaviours=ws.behaviours_dir, cells=cells,
                      listener=_Progress(), note=note, launch=launch_id)
    last = report.last
    emit(report.to_dict(), as_json,
         lambda: click.echo(f"{last.run} {last.status} {last.outcome}".strip()))
    if not report.ok:
        raise CommandError(report.failure, as_json=as_json)


@click.command("graph")
@click.argument("name")
@click.option("--current", default=None, metavar="STATE", help="Highlight this state.")
@data_command
def graph(name: str, current: str | None, home: str | None, as_json: bool) -> None:
    """Print a Mermaid stateDiagram-v2 of behaviour NAME.

    A behaviour that fails validation is still drawn (to help fix it); its first problem is
    the error (exit code 2).
    """
    tree = _load(home, name)
    text = mermaid(tree, current)
    problems = [str(p) for p in check_tree(tree)]
    doc: dict[str, Any] = {"mermaid": text}
    if problems:
        doc["problems"] = problems
    emit(doc, as_json, lambda: click.echo(text))
    if problems:
        more = f" (and {len(problems) - 1} more: `cell check {tree.path}`)" \
            if len(problems) > 1 else ""
        raise CommandError(f"the behaviour is not valid: {problems[0]}{more}", kind="bad_input",
                           as_json=as_json)


@click.group("runs")
def runs() -> None:
    """List, show and supervise runs (pause, resume, preempt, abort, force, confirm)."""


def _result(status: str, outcome: str) -> str:
    """A run's status, and its outcome when that says more (``finished done``)."""
    return status if outcome in ("", status) else f"{status} {outcome}"


@runs.command("ls")
@click.option("--behaviour", default=None, help="Only runs of this behaviour.")
@click.option("--limit", type=click.IntRange(1), default=None, help="The last N runs.")
@data_command
def runs_ls(behaviour: str | None, limit: int | None, home: str | None, as_json: bool) -> None:
    """Every run, oldest first (a run whose process died shows as interrupted)."""
    found = list_runs(open_store(home).db, behaviour=behaviour, limit=limit)

    def human() -> None:
        if not found:
            click.echo("no runs yet")
            return
        print_table(["run", "behaviour", "result", "last state", "by", "started (UTC)"],
                    [[r.run, r.behaviour, _result(r.status, r.outcome)
                      + (f" ({r.note})" if r.note else ""), r.last_state or "-",
                      r.user, r.started[:19].replace("T", " ")] for r in found], keys=2)

    emit({"runs": [r.to_dict() for r in found]}, as_json, human)


@runs.command("show")
@click.argument("run_id", metavar="RUN")
@data_command
def runs_show(run_id: str, home: str | None, as_json: bool) -> None:
    """The summary and journal of RUN (a unique prefix of the id is enough)."""
    summary, entries = show_run(open_store(home).db, run_id)

    def human() -> None:
        s = summary
        click.echo(f"run {s.run}: {s.behaviour} {s.status} {s.outcome}".rstrip())
        click.echo(f"  by {s.user} on cell {s.cell}, {s.started} .. {s.ended or '-'}")
        click.echo(f"  last state: {s.last_state or '-'}" + (f"; error: {s.error}"
                                                             if s.error else ""))
        for e in entries:
            rest = {k: v for k, v in e.items() if k not in ("seq", "kind", "t", "wall")}
            click.echo(f"  {float(e.get('t', 0)):9.3f}  {e.get('kind'):<16} {rest}")

    emit({"summary": summary.to_dict(), "journal": entries}, as_json, human)


def _add_supervision(name: str, help_text: str, takes_arg: bool) -> None:
    def action(run_id: str | None, home: str | None, as_json: bool, arg: str = "",
               wait: float = 5.0) -> None:
        out = supervise(open_store(home), name, arg, run=run_id, wait=wait).to_dict()
        emit(out, as_json, lambda: click.echo(f"{out['run']}: {name} {arg} -> "
                                              f"{out['result']}".replace("  ", " ")))

    fn: Any = action
    fn = data_command(fn)
    fn = click.option("--wait", type=click.FloatRange(0.0), default=5.0, show_default=True,
                      help="Seconds to wait for the executor's answer.")(fn)
    fn = click.argument("run_id", metavar="[RUN]", required=False)(fn)
    if takes_arg:
        fn = click.argument("arg", metavar="OUTCOME" if name == "force" else "LEVEL")(fn)
    runs.command(name, help=help_text)(fn)


for _name, _help, _arg in (
        ("pause", "Hold RUN before its next state (the active state finishes).", False),
        ("resume", "Continue a paused RUN.", False),
        ("preempt", "Stop RUN now: the active state stops its motion; the cell is left safe.",
         False),
        ("abort", "Stop RUN now with a safe stop of the cell (brakes and plungers engaged).",
         False),
        ("force", "Take OUTCOME of RUN's active state now (the state is preempted).", True),
        ("autonomy", "Change RUN's autonomy level (off, low, high, full).", True),
        ("confirm", "Confirm RUN's oldest open operator request.", False),
        ("decline", "Decline RUN's oldest open operator request.", False)):
    _add_supervision(_name, _help, _arg)


@click.group("behaviours")
def behaviours() -> None:
    """The workspace's behaviour files (<workspace>/behaviours/)."""


def _first_problem(entry: BehaviourEntry, folder: str, home: str | None) -> str:
    """``NAME: FILE:LINE: message; fix: ...`` of an entry with problems, and the command that
    lists them all when there are more."""
    first = entry.problems[0]
    where = str(first.where).removeprefix(folder)
    more = len(entry.problems) - 1
    check = f"cell check {entry.path.stem}" + (f" --home {home}" if home else "")
    return f"{entry.name}: {where}: {first.message}; fix: {first.fix}" + (
        f" (+{more} more: `{check}`)" if more else "")


#: Characters of skill names the ``skills`` column of ``cell behaviours ls`` shows before
#: "+N more" (``--json`` lists them all).
SKILLS_SHOWN = 24


def _skills_text(names: tuple[str, ...]) -> str:
    """The first skill names that fit in :data:`SKILLS_SHOWN` characters, then ``+N more``."""
    shown: list[str] = []
    for name in names:
        if shown and len(", ".join([*shown, name])) > SKILLS_SHOWN:
            break
        shown.append(name)
    more = len(names) - len(shown)
    return ", ".join(shown) + (f" +{more} more" if more else "") if names else "-"


@behaviours.command("ls")
@data_command
def behaviours_ls(home: str | None, as_json: bool) -> None:
    """Every behaviour file: valid or its first problem, the skills it names, its description
    and the result of its last run.

    The check is the console's (Sequences screen): structure, outcomes, reachability, cycles
    and skills in the store. Devices and components need the cell: `cell check NAME` checks
    them too. A file that does not parse is listed with why.
    """
    ws = workspace(home)
    folder = ws.behaviours_dir
    found = list_behaviours(folder, open_store(home), runs=True)

    def human() -> None:
        if not found:
            init = "cell init" + (f" --home {home}" if home else "")
            click.echo(f"no behaviours in {folder}; `{init}` writes the examples")
            return
        print_table(["name", "check", "last run", "skills", "description"],
                    [[e.name, e.status,
                      _result(e.last_run.status, e.last_run.outcome) if e.last_run else "-",
                      _skills_text(e.skills), " ".join(e.description.split()) or "-"]
                     for e in found])
        bad = [e for e in found if not e.ok]
        if bad:
            click.echo(f"\nfirst problem of each of the {len(bad)} that cannot run:")
            width = terminal_width()
            for e in bad:
                click.echo(textwrap.fill(_first_problem(e, f"{folder}/", home), width,
                                         initial_indent="  ", subsequent_indent="    ",
                                         break_on_hyphens=False))

    emit({"folder": str(folder), "behaviours": [e.to_dict() for e in found]}, as_json, human)


def register(group: click.Group) -> None:
    """Add the behaviour commands to the ``cell`` group."""
    for cmd in (check, run, graph, runs, behaviours):
        group.add_command(cmd)


__all__ = ["behaviours", "check", "graph", "register", "run", "runs"]
