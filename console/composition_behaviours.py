"""Composition root of ``cell run`` / ``cell check``: builds the cell a behaviour runs on.

The only module of the behaviour commands that touches :mod:`sim`. ``sim`` (the default) is
the workspace's simulated cell in its persisted state (:func:`console.composition_sim.
open_cell`: ``cell.yaml`` and ``sim_state.json`` written by ``cell init`` and every ``cell sim``
command), or the default simulated cell when the workspace has none; after a run its state is
saved back, so the next command continues from where the run left the cell. ``fake`` is the
engine's scripted fake cell on a manual clock (instant; for tests and dry runs of the logic).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any, Literal, cast

from engine.fake import default_fake_cell
from engine.ports import Cell
from engine.workspace import Workspace

CellKind = Literal["sim", "fake"]
CELL_KINDS: tuple[CellKind, ...] = ("sim", "fake")


def make_cell(kind: CellKind, workspace_root: Path,
              note: Callable[[str], None] | None = None) -> Cell:
    """The cell of ``kind`` for the workspace (the fake cell, with a note, when the simulation
    cannot be imported)."""
    if kind == "fake":
        return default_fake_cell()
    from engine.remote import connect

    served = connect(workspace_root)
    if served is not None:
        if note is not None:
            note(f"note: running on the cell server's cell ({served.mode}, rate {served.rate:g})")
        return cast(Cell, served)
    try:
        from sim.cell import make_sim_cell

        from .composition_sim import CELL_FILE, open_cell
    except ImportError as exc:  # pragma: no cover - sim is part of the package
        if note is not None:
            note(f"note: the simulated cell is not available ({exc}); using the fake cell")
        return default_fake_cell()
    # cast: SimCell implements the ports structurally (tests/cell_contract checks it at run time)
    if (workspace_root / CELL_FILE).is_file():
        return cast(Cell, open_cell(Workspace(workspace_root)))
    if note is not None:
        note(f"note: no {CELL_FILE} in {workspace_root} (run `cell init`); using the default "
             "simulated cell, whose state is not kept")
    return cast(Cell, make_sim_cell())


def keep_cell(kind: CellKind, cell: Cell, workspace_root: Path) -> None:
    """Persist the simulated cell's state after a run (nothing for the fake cell)."""
    from engine.remote import RemoteCell

    if kind != "sim" or isinstance(cell, RemoteCell):   # the server keeps its own state
        return
    from .composition_sim import CELL_FILE, save_state
    if (workspace_root / CELL_FILE).is_file() and hasattr(cell, "sim_state"):
        save_state(cast(Any, cell), Workspace(workspace_root))


def close_cell(cell: Cell) -> None:
    """Release the cell after a command: a simulation's physics client and its ownership of the
    workspace's cell, or a served cell's connection."""
    close = getattr(cell, "close", None)
    if callable(close):
        close()
