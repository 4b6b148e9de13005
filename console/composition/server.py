"""The cell server of ``cell server start``: the workspace's simulated cell, served to the
console, behaviour runs and scripts (:mod:`console.cell_server`, :mod:`engine.remote`)."""

from __future__ import annotations

from collections.abc import Callable

from engine.operations.layouts import accepted_version
from engine.remote import ServerInfo, ServerMode
from engine.remote.wire import DEFAULT_STALL_LIMIT
from engine.store import Database, SkillStore
from engine.workspace import Workspace, open_workspace
from sim.cell import SimCell
from sim.cell.persistence import CellFiles

from ..cell_server import run_server
from .cells import open_cell
from .layout_apply import follow_layouts
from .sim import init_workspace

#: What the server serves (its info file and ``cell server status`` say so).
LABEL = "simulated cell"


def served_cell(ws: Workspace) -> SimCell:
    """The workspace's simulated cell, owned by the server; a new workspace is first set up as
    ``cell init`` does."""
    if not CellFiles(ws.root).installed():
        init_workspace(str(ws.root))
    return open_cell(ws, owner="the cell server")


def serve(home: str | None, *, mode: ServerMode = "realtime", rate: float = 1.0,
          idle_exit: float | None = None, ready: Callable[[ServerInfo], object] | None = None,
          stall_limit: float = DEFAULT_STALL_LIMIT) -> None:
    """Serve the workspace's simulated cell until SIGTERM/SIGINT, or until no client was
    connected for ``idle_exit`` seconds (blocks); its state is saved in the workspace."""
    ws = open_workspace(home)
    version = accepted_version(SkillStore(ws.store_dir))   # read before the cell is built
    run_server(served_cell(ws), ws.root, label=LABEL, mode=mode, rate=rate,
               idle_exit=idle_exit, persist=CellFiles(ws.root).save_state,
               store_stamp=Database(ws.store_dir).change_stamp, ready=ready,
               on_store_change=follow_layouts(ws, version), stall_limit=stall_limit)
