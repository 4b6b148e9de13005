"""``cell server``: the process that owns the workspace's simulated cell.

The console starts it when it opens (and leaves it running when it closes, so runs go on);
``cell run`` uses it when it runs, so the console shows the run's motion. Without a server,
``cell run`` and ``cell sim`` simulate the cell in their own process.
"""

from __future__ import annotations

import sys
import time
from typing import Any

import click

from console import cell_server
from engine.remote.wire import DEFAULT_STALL_LIMIT

from ._common import (
    EXIT_CODES,
    CommandError,
    emit,
    handle_errors,
    home_option,
    json_option,
    workspace,
)

_MODE_HELP = ("realtime: cell time passes by itself at --rate (what the console shows); "
              "lockstep: time passes only while a client waits (as fast as possible; for "
              "headless batches).")


@click.group("server")
def server() -> None:
    """Start, stop or inspect the workspace's cell server.

    \b
    The server owns the simulated cell: the console, `cell run NAME` and scripts are its clients
    and all act on the one cell. It keeps running when the console closes (runs go on) and
    saves the cell's state every few seconds and when it stops.
    """


@server.command("start")
@click.option("--mode", type=click.Choice(["realtime", "lockstep"]), default="realtime",
              show_default=True, help=_MODE_HELP)
@click.option("--rate", type=click.FloatRange(min=0.01, max=1000.0), default=1.0,
              show_default=True, help="Cell seconds per wall second in realtime mode.")
@click.option("--idle-exit", "idle_exit", type=click.FloatRange(min=0.0), default=0.0,
              show_default=True, metavar="SECONDS", help="Stop after this long with no client "
              "(no console, no run); 0 = never. Servers the console starts use 900.")
@click.option("--stall-limit", "stall_limit", type=click.FloatRange(min=0.5, max=3600.0),
              default=DEFAULT_STALL_LIMIT, show_default=True, metavar="SECONDS",
              help="Clients wait this long for an answer before they report the server "
              "stalled (a run then stops); a server stalled this long (stopped by a signal, "
              "starved) safe-stops the cell when it resumes.")
@click.option("--foreground", is_flag=True,
              help="Serve in this process until Ctrl+C or SIGTERM (for systemd); by default "
              "the server is started detached and this command returns once it answers.")
@home_option
@json_option
@handle_errors
def start(mode: str, rate: float, idle_exit: float, stall_limit: float, foreground: bool,
          home: str | None, as_json: bool) -> None:
    """Start the cell server of the workspace (the first start builds the workspace)."""
    root = workspace(home).root
    cell_server.socket_address(root)    # a socket folder that is not the user's: refused now
    idle = idle_exit or None
    if foreground:
        from console.composition.server import serve

        serve(str(root), mode=mode, rate=rate, idle_exit=idle,  # type: ignore[arg-type]
              stall_limit=stall_limit)
        return
    t0 = time.monotonic()
    remote = cell_server.start_server(root, mode=mode, rate=rate,  # type: ignore[arg-type]
                                      idle_exit=idle, stall_limit=stall_limit)
    remote.close()
    st = cell_server.server_status(root)
    st["start_s"] = time.monotonic() - t0
    emit(st, as_json, lambda: click.echo(_status_line(st)))


@server.command("stop")
@home_option
@json_option
@handle_errors
def stop(home: str | None, as_json: bool) -> None:
    """Stop the cell server (it safe-stops the cell: brakes engaged, arm holding; and saves
    the cell's state). Runs using it fail with a lost-connection error."""
    res = cell_server.stop_server(workspace(home).root)
    if not res["stopped"]:
        raise CommandError(res["reason"], kind="not_found", as_json=as_json)
    emit(res, as_json, lambda: click.echo(f"cell server pid {res['pid']} stopped"))


@server.command("status")
@home_option
@json_option
@handle_errors
def status(home: str | None, as_json: bool) -> None:
    """Whether the server runs (or is stalled: alive but not answering), its mode, uptime,
    clients, real-time factor and the stalls it noticed. Exit code 3 when no server runs."""
    st = cell_server.server_status(workspace(home).root)
    emit(st, as_json, lambda: click.echo(_status_line(st)))
    if not st.get("running"):
        sys.exit(EXIT_CODES["not_found"])


def _status_line(st: dict[str, Any]) -> str:
    if not st.get("running"):
        return f"no cell server runs for {st['home']} (the console starts one)"
    if st.get("stalled"):
        return f"stalled: {st['reason']}"
    line = (f"cell server pid {st['pid']}: {st['label']} {st['cell']!r}, {st['mode']} rate "
            f"{st['rate']:g}, up {st['uptime']:.0f} s, cell time {st['cell_time']:.1f} s "
            f"(x{st['rtf']:.2f}), {st['sessions']} client(s)")
    if st.get("last_stall_ago") is not None:
        line += (f"; last stall {st['last_stall']:.1f} s long, {st['last_stall_ago']:.0f} s "
                 "ago" + (" (the cell was safe-stopped)"
                          if st["last_stall"] >= st["stall_limit"] else ""))
    return line
