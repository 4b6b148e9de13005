"""The console (``cell`` with no arguments): its cell, the cell's picture and the app.

The cell is the workspace's simulated cell served by the workspace's cell server
(:func:`console.cell_server.start_server`; started detached when none runs; on first use it
writes the default ``cell.yaml``, the example behaviours and their skills), unless
``$CELL_CONSOLE_CELL=fake`` asks for the engine's scripted fake cell (instant start, no
physics; used by the pseudo-terminal test). When the simulation cannot be imported the console
uses the fake cell and says so in its title.
"""

from __future__ import annotations

import importlib.util
import os
import sys
from collections.abc import Callable
from functools import partial
from importlib.resources import files
from pathlib import Path
from typing import Any, cast

from engine.fake import default_fake_cell
from engine.ports import Cell
from engine.workspace import Workspace, open_workspace

from ..cell_server import start_server
from ..tui.context import SnapshotRenderer, render_cell
from ..tui.layout_plot import plot_layout_in_process

#: Environment variable choosing the console's cell: ``sim`` (default) or ``fake``.
CELL_VAR = "CELL_CONSOLE_CELL"
#: The layout problem the Jobs screen offers first (the shipped headlight housings).
DEFAULT_PROBLEM = files("sim.cell") / "data" / "headlights_problem.yaml"
#: Command that draws a layout solution in a separate process (:mod:`.layout_plot`).
PLOT_LAYOUT_COMMAND = [sys.executable, "-m", "console.composition.layout_plot"]


def served_cell_factory(root: Path) -> Callable[[], Cell]:
    """Connects to the workspace's cell server, starting a detached one on first use: the
    simulation runs in the server's process, never in the console's."""
    return lambda: cast(Cell, start_server(root))


def console_cell(ws: Workspace, kind: str | None = None
                 ) -> tuple[Callable[[], Cell], SnapshotRenderer | None, str]:
    """``(cell_factory, renderer, label)`` for the workspace; ``kind`` ``sim`` or ``fake``
    (default ``$CELL_CONSOLE_CELL`` or ``sim``)."""
    kind = kind or os.environ.get(CELL_VAR, "sim")
    if kind == "fake":
        return default_fake_cell, None, "fake cell"
    if importlib.util.find_spec("pybullet") is None:   # the server would need it
        return default_fake_cell, None, "fake cell (simulation not available)"
    return served_cell_factory(ws.root), render_cell, "simulated cell"


def _submit_layout(*args: Any, **kwargs: Any) -> Any:
    """:func:`.layout.submit_layout`, imported at the first submission (it checks the problem
    with :mod:`sim.layout`, which needs scipy: not before the console's first frame)."""
    from .layout import submit_layout

    return submit_layout(*args, **kwargs)


def job_extras(kind: str) -> dict[str, Any]:
    """Services of the Jobs and Sequences screens (layout jobs need :mod:`sim`)."""
    return {"submit_layout": _submit_layout,
            "plot_layout": partial(plot_layout_in_process, command=PLOT_LAYOUT_COMMAND),
            "default_problem": str(DEFAULT_PROBLEM),
            "run_cell": "fake" if kind.startswith("fake") else "sim"}


def build_app(home: str | None = None, kind: str | None = None, **kwargs: Any) -> Any:
    """The console app on the workspace ``home`` (see :func:`console.tui.app.make_app`)."""
    from ..tui.app import make_app

    ws = open_workspace(home)
    factory, renderer, label = console_cell(ws, kind)
    extras = {**job_extras(label), **kwargs.pop("extras", {})}
    kwargs.setdefault("freeze_gc", True)
    return make_app(ws, factory, renderer=renderer, cell_label=label, extras=extras, **kwargs)
