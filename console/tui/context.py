"""Everything the console's screens need, built once by the composition root."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from engine.capabilities import Renderer
from engine.errors import BadInput
from engine.ports import Cell
from engine.provenance import current_user
from engine.store import SkillStore
from engine.workspace import Workspace

#: Renders a picture of the cell into a PNG file (runs on the cell driver's thread).
SnapshotRenderer = Callable[[Cell, Path], None]
#: Size of the Cell screen's picture [px].
PICTURE_SIZE = (160, 120)


def render_cell(cell: Cell, out: Path) -> None:
    """The Cell screen's picture of a cell that can draw itself
    (:class:`engine.capabilities.Renderer`) as the PNG ``out``.

    A served cell is asked through the wire whether its cell draws itself (today's client
    answers ``isinstance`` by asking the server for the member).
    """
    if not isinstance(cell, Renderer):
        raise BadInput(f"expected a cell that can draw itself, got {type(cell).__name__}")
    width, height = PICTURE_SIZE
    cell.snapshot(out, width=width, height=height)


@dataclass
class ConsoleContext:
    """Services of one console session.

    Attributes
    ----------
    workspace : Workspace
    store : SkillStore
    cell_factory : callable or None
        Makes the cell (called once, on the cell driver's thread side); None: no cell.
    user : str
        Operator (OS user).
    robot : str
        Robot model for provenance.
    renderer : callable or None
        ``renderer(cell, png_path)``: picture of the cell for the Cell screen (None: none).
    cell_label : str
        What the cell is (``simulated cell``, ``fake cell``), for the title.
    run_command : list of str
        Command prefix that starts a detached sequence run (``[python, -m, console.cli]``).
    lease_ttl : float
        Seconds without heartbeat after which a dropped controller loses control.
    extras : dict
        Room for services that later issues add (jobs API, executor control channel).
    """

    workspace: Workspace
    store: SkillStore
    cell_factory: Callable[[], Cell] | None = None
    user: str = field(default_factory=current_user)
    robot: str = ""
    renderer: SnapshotRenderer | None = None
    cell_label: str = ""
    run_command: list[str] = field(default_factory=list)
    lease_ttl: float = 15.0
    extras: dict[str, Any] = field(default_factory=dict)
