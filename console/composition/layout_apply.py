"""Wiring of the cell server's layout follower: build the served simulated cell anew on a
newly accepted layout (:class:`engine.operations.layouts.LayoutFollower` decides when).

:func:`follow_layouts` returns the server's ``on_store_change``: it checks the accepted layout
when the store changes and, when the follower says so, asks the server to swap the cell
(:meth:`engine.remote.CellServer.replace_cell`, under the cell lock, only while no client's
motion runs) for one built on the new layout (:func:`apply_layout`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from engine.capabilities import Closeable, Persistable
from engine.operations.layouts import LayoutFollower
from engine.ports import Cell
from engine.remote import CellServer
from engine.store import SkillStore
from engine.workspace import Workspace
from sim.cell import SimCell
from sim.cell.persistence import CellFiles

from .cells import build_owned_cell

#: Who owns the cell while the server serves it (what a refused second owner is told).
OWNER = "the cell server"


class Rebuild:
    """``build(old) -> new`` for :meth:`CellServer.replace_cell`: the cell of ``cell.yaml``
    with its hexapods where ``solution`` puts them, in the old cell's saved state.

    The new configuration is read (and checked against the cell: BadInput when the layout
    does not fit) when this is made, before the old cell is touched. The old cell is saved
    and closed (releasing the workspace's cell) and the new one built; if that fails, the old
    configuration is built again and served on, and ``error`` says why.
    """

    def __init__(self, ws: Workspace, solution: dict[str, Any]) -> None:
        self.ws = ws
        self.config = CellFiles(ws.root).load_config(solution)
        self.error: Exception | None = None

    def __call__(self, old: Cell) -> Cell:
        files = CellFiles(self.ws.root)
        old_config = old.config if isinstance(old, SimCell) else None
        if isinstance(old, Persistable):
            files.save_state(old)
        if isinstance(old, Closeable):
            old.close()
        try:
            return build_owned_cell(self.ws, self.config, OWNER)
        except Exception as exc:
            if old_config is None:
                raise
            self.error = exc
            return build_owned_cell(self.ws, old_config, OWNER)


def apply_layout(server: CellServer, ws: Workspace, solution: dict[str, Any]) -> bool:
    """Serve the cell built on ``solution`` (see :class:`Rebuild`); False when a client's
    motion runs (nothing changed). Raises BadInput when the layout does not fit the cell and
    the error of a failed build (the old cell is served on)."""
    build = Rebuild(ws, solution)
    done = server.replace_cell(build)
    if build.error is not None:
        raise build.error
    return done


def follow_layouts(ws: Workspace, version: int | None) -> Callable[[CellServer], None]:
    """The cell server's ``on_store_change``: keep the served cell on the newest accepted
    layout (``version``: the one it was built on, None for ``cell.yaml``'s)."""
    store = SkillStore(ws.store_dir)
    follower: LayoutFollower | None = None

    def on_store_change(server: CellServer) -> None:
        nonlocal follower
        if follower is None:
            follower = LayoutFollower(store, server.cell.name, version,
                                      lambda solution: apply_layout(server, ws, solution))
        follower.check()

    return on_store_change
