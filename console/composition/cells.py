"""Factories of the cell a command acts on.

* :func:`open_cell` -- the workspace's simulated cell in its saved state (``cell.yaml``,
  ``sim_state.json``, ``frames.json``: :class:`sim.cell.persistence.CellFiles`), owned by the
  calling process until it is closed;
* :func:`make_cell` -- the cell a behaviour runs on (``cell run``, ``cell check``): the cell
  server's when one runs, else the workspace's simulated cell (its state saved back by
  :func:`keep_cell`), else the default simulated cell; or the engine's scripted fake cell on a
  manual clock (instant; for tests and dry runs of the logic).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Literal, cast

from engine.capabilities import Closeable, Persistable
from engine.fake import default_fake_cell
from engine.operations import layouts
from engine.ports import Cell
from engine.remote import RemoteCell, connect, hold_cell
from engine.store import SkillStore
from engine.workspace import Workspace

if TYPE_CHECKING:
    from sim.cell import SimCell
    from sim.cell.config import CellConfig

CellKind = Literal["sim", "fake"]
CELL_KINDS: tuple[CellKind, ...] = ("sim", "fake")


def open_cell(ws: Workspace, owner: str = "a cell command") -> SimCell:
    """The simulated cell of the workspace, in its saved state.

    The hexapods stand where the operator's accepted layout puts them
    (:func:`engine.operations.layouts.accepted`), else where ``cell.yaml`` says. The calling
    process becomes the owner of the workspace's cell until the cell is closed
    (:func:`engine.remote.hold_cell`): a second process that tries -- another command, or a
    cell server -- gets :class:`~engine.errors.CellBusy` naming ``owner``, instead of moving a
    second copy of the cell and overwriting the saved state.
    """
    from sim.cell.persistence import CellFiles

    layout = layouts.accepted(SkillStore(ws.store_dir))
    return build_owned_cell(ws, CellFiles(ws.root).load_config(
        None if layout is None else layout[1]), owner)


def build_owned_cell(ws: Workspace, config: CellConfig, owner: str) -> SimCell:
    """The workspace's simulated cell built on ``config``, its saved state restored, owned by
    this process (as ``owner``) until it is closed (:func:`engine.remote.hold_cell`)."""
    from sim.cell.persistence import CellFiles

    lock = hold_cell(ws.root, owner)
    try:
        cell = CellFiles(ws.root).build_cell(config)
    except BaseException:
        lock.release()
        raise
    cell.on_close(lock.release)
    return cell


def save_cell(cell: Persistable, ws: Workspace) -> Path:
    """Write the simulated cell's state into the workspace (``sim_state.json``)."""
    from sim.cell.persistence import CellFiles

    return CellFiles(ws.root).save_state(cell)


def make_cell(kind: CellKind, workspace_root: Path,
              note: Callable[[str], None] | None = None) -> Cell:
    """The cell of ``kind`` for the workspace (the fake cell, with a note, when the simulation
    cannot be imported)."""
    if kind == "fake":
        return default_fake_cell()
    served = connect(workspace_root)
    if served is not None:
        if note is not None:
            note(f"note: running on the cell server's cell ({served.mode}, rate {served.rate:g})")
        return cast(Cell, served)
    try:
        from sim.cell import make_sim_cell
        from sim.cell.persistence import CELL_FILE, CellFiles
    except ImportError as exc:  # pragma: no cover - sim is part of the package
        if note is not None:
            note(f"note: the simulated cell is not available ({exc}); using the fake cell")
        return default_fake_cell()
    # cast: SimCell implements the ports structurally (tests/cell_contract checks it at run time)
    if CellFiles(workspace_root).installed():
        return cast(Cell, open_cell(Workspace(workspace_root)))
    if note is not None:
        note(f"note: no {CELL_FILE} in {workspace_root} (run `cell init`); using the default "
             "simulated cell, whose state is not kept")
    return cast(Cell, make_sim_cell())


def keep_cell(kind: CellKind, cell: Cell, workspace_root: Path) -> None:
    """Save the workspace's simulated cell after a run (nothing for the fake cell, for a served
    cell -- the server keeps its own state -- or for the default cell)."""
    if kind != "sim" or isinstance(cell, RemoteCell) or not isinstance(cell, Persistable):
        return
    from sim.cell.persistence import CellFiles

    files = CellFiles(workspace_root)
    if files.installed():
        files.save_state(cell)


def close_cell(cell: Cell) -> None:
    """Release the cell after a command: a simulation's physics client and its ownership of the
    workspace's cell, or a served cell's connection."""
    if isinstance(cell, Closeable):
        cell.close()
