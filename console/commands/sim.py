"""``cell init`` and ``cell sim``: the simulated cell (PyBullet) of a workspace.

``cell init`` writes the default ``cell.yaml`` into the workspace; ``cell sim
rail|table|hexapods`` run the reconfiguration operations (:mod:`engine.operations.reconfigure`)
on the simulated cell, ``cell sim program NAME`` runs a reconfiguration program taught by
guidance, ``cell sim snapshot`` renders the cell and ``cell sim status`` prints every device.
Every command prints the checks it made with their margins (``--json``: one document with
``checks``, the program report and the status). The state persists in the workspace between
commands (``sim_state.json``). While a cell server runs, ``status`` and ``snapshot`` read its
live cell; the programs need the cell in their own process and are refused until the server
stops.

Exit codes: 0 ok, 1 a device refused or failed (the cell is left safe), 2 bad input.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import click

from ._common import emit, handle_errors, home_option, json_option, open_store, workspace


def _checks_lines(checks: list[dict[str, Any]]) -> list[str]:
    return [f"  check {c['name']:<46} {c['value']:.4g} {c['unit']} (limit {c['limit']:.4g}, "
            f"margin {c['margin']:.4g}) {'ok' if c['ok'] else 'FAILED'}" for c in checks]


def _status_lines(st: dict[str, Any]) -> list[str]:
    arm = st["arm"]
    lines = [f"cell {st['name']}  t = {st['time']:.2f} s  mode {st['mode']}",
             f"  rail      position {st['rail']['position']:.4f} m  brakes "
             f"{'engaged' if st['rail']['brakes_engaged'] else 'RELEASED'}",
             f"  table     angle {st['table']['angle']:.4f} rad  index {st['table']['index']}  "
             f"plungers {'engaged' if st['table']['plungers_engaged'] else 'RETRACTED'}",
             f"  workpiece {st['workpiece']}"]
    for name, h in st["hexapods"].items():
        top = ", ".join(f"{v:.4f}" for v in h["top_pose"][:3])
        lines.append(f"  {name:<9} top ({top}) m  margin {h['min_margin']:.4f}  brakes "
                     f"{'engaged' if h['brakes_engaged'] else 'RELEASED'}")
    tc = st["tool_changer"]
    lines.append(f"  changer   {'locked' if tc['locked'] else 'open'}  air "
                 f"{'on' if tc['air'] else 'off'}  attached {tc['attached'] or '-'}")
    lines.append("  arm       tool (" + ", ".join(f"{v:.3f}" for v in arm["tool_pose"][:3])
                 + f") m  protective stop: {arm['protective_stop'] or 'none'}")
    return lines


def _report_lines(data: dict[str, Any]) -> list[str]:
    out = []
    rep = data.get("report")
    if rep is not None:
        out.append(f"{rep['program']}: {'ok' if rep['ok'] else 'FAILED ' + rep['error']} "
                   f"({rep['duration']:.2f} s cell time)")
        out += [f"  step {s['name']:<30} {s['start']:8.2f}-{s['end']:8.2f} s "
                f"{'ok' if s['ok'] else 'FAILED'}" for s in rep["steps"]]
    out += _checks_lines(data["checks"])
    if data.get("real_time_factor"):
        out.append(f"  simulated {data['sim_seconds']:.2f} s in {data['wall_seconds']:.2f} s "
                   f"(real-time factor {data['real_time_factor']:.0f})")
    return out


def _run(home: str | None, as_json: bool, action: Callable[[Any], dict[str, Any]],
         human: Callable[[dict[str, Any]], list[str]], *, read_only: bool = False) -> None:
    """Run ``action`` on the workspace's simulated cell. A ``read_only`` action uses the cell
    server's live cell when one runs; the others need the cell in this process (and are
    refused, naming the server, while it holds the cell)."""
    from engine.remote import connect

    ws = workspace(home)
    if read_only:
        served = connect(ws.root)
        if served is not None:
            with served:
                data = action(served)
            emit(data, as_json, lambda: click.echo("\n".join(human(data))))
            return
    from console.composition import sim as comp  # the simulation, in this process

    with comp.open_cell(ws) as cell:
        try:
            data = action(cell)
        finally:
            comp.save_cell(cell, ws)
    emit(data, as_json, lambda: click.echo("\n".join(human(data))))


@click.command("init")
@home_option
@json_option
@click.option("--force", is_flag=True, help="Overwrite an existing cell.yaml.")
@handle_errors
def init(home: str | None, as_json: bool, force: bool) -> None:
    """Write the default simulated cell (cell.yaml) into the workspace and reset its state."""
    from console.composition import sim as comp

    data = comp.init_workspace(home, force)

    def human() -> None:
        word = "wrote" if data["written"] else "kept existing"
        click.echo(f"{word} {data['cell_yaml']}; simulation state reset "
                   f"({data['state']}, cell built in {data['build_ms']:.0f} ms)")
        click.echo("\n".join(_checks_lines(data["checks"])))

    emit(data, as_json, human)


@click.group("sim")
def sim() -> None:
    """The simulated cell of the workspace (PyBullet, DIRECT mode).

    \b
    The state (rail, table, hexapod plates, tool changer) persists in <home>/sim_state.json.
    """


@sim.command("snapshot")
@home_option
@json_option
@click.option("--out", type=click.Path(dir_okay=False), default="cell.png", show_default=True,
              help="PNG file to write.")
@click.option("--width", type=click.IntRange(16, 1920), default=320, show_default=True)
@click.option("--height", type=click.IntRange(16, 1080), default=240, show_default=True)
@handle_errors
def snapshot(home: str | None, as_json: bool, out: str, width: int, height: int) -> None:
    """Render the cell with the TinyRenderer camera into a PNG."""
    from engine.operations import reconfigure

    target = Path(out).absolute()       # a cell server writes it from its own folder
    _run(home, as_json, lambda cell: reconfigure.render(cell, target, width, height),
         lambda d: [f"wrote {d['out']} ({d['width']}x{d['height']}, {d['render_ms']:.0f} ms "
                    f"render + {d['write_ms']:.0f} ms write)", *_checks_lines(d["checks"])],
         read_only=True)


@sim.command("rail")
@home_option
@json_option
@click.option("--to", "position", type=float, required=True, help="Target position [m].")
@click.option("--plot", type=click.Path(dir_okay=False), default=None,
              help="Write the joint torques during the push (Fig. 2.5d) to this PNG.")
@handle_errors
def rail(home: str | None, as_json: bool, position: float, plot: str | None) -> None:
    """Push the robot base along the passive rail to --to X (thesis 3.2, steps 1-7)."""
    from console.composition import sim as comp
    from engine.operations import reconfigure

    _run(home, as_json,
         lambda cell: reconfigure.move_rail(cell, position, plot=None if plot is None
                                            else Path(plot), plotter=comp.TORQUE_PLOT),
         _report_lines)


@sim.command("table")
@home_option
@json_option
@click.option("--index", type=int, required=True, help="Target index of the rotary table.")
@handle_errors
def table(home: str | None, as_json: bool, index: int) -> None:
    """Turn the passive rotary table to --index K through its handle."""
    from engine.operations import reconfigure

    _run(home, as_json, lambda cell: reconfigure.turn_table(cell, index), _report_lines)


@sim.command("hexapods")
@home_option
@json_option
@click.option("--solution", type=click.Path(dir_okay=False, exists=True), default=None,
              help="Layout solution JSON (default: the one in cell.yaml).")
@click.option("--to", "workpiece", required=True, help="Workpiece to reconfigure for.")
@click.option("--plot", type=click.Path(dir_okay=False), default=None,
              help="Write the leg lengths along the carries to this PNG.")
@handle_errors
def hexapods(home: str | None, as_json: bool, solution: str | None, workpiece: str,
             plot: str | None) -> None:
    """Reconfigure every hexapod's top plate for --to WORKPIECE along the via-T0 paths (3.23)."""
    from console.composition import sim as comp
    from engine.operations import reconfigure

    _run(home, as_json,
         lambda cell: reconfigure.reconfigure_hexapods(
             cell, workpiece, solution=None if solution is None else Path(solution),
             plot=None if plot is None else Path(plot), plotter=comp.LEG_PLOT),
         lambda d: [f"hexapods: {d['from']} -> {d['to']}", *_report_lines(d)])


@sim.command("program")
@home_option
@json_option
@click.argument("name")
@handle_errors
def program(home: str | None, as_json: bool, name: str) -> None:
    """Run the taught reconfiguration program NAME (thesis 3.2).

    NAME is a skill of kind reconfiguration, taught on the console's Teach screen (program
    mode): the seven steps are generated from its taught initial and final poses and run from
    where the part is now. `cell skills show NAME` prints them.
    """
    from engine.operations import reconfigure

    store = open_store(home)
    _run(home, as_json, lambda cell: reconfigure.run_program(cell, store, name),
         lambda d: [f"program {d['program']['name']} v{d['program']['version']}: "
                    f"{d['program']['target']}", *_report_lines(d)])


@sim.command("status")
@home_option
@json_option
@handle_errors
def status(home: str | None, as_json: bool) -> None:
    """Every device of the simulated cell and the margins of its current state."""
    from engine.operations import reconfigure

    _run(home, as_json, reconfigure.cell_status,
         lambda d: [*_status_lines(d["status"]), *_checks_lines(d["checks"])], read_only=True)
