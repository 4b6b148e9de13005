"""Composition root of the console (``cell`` with no arguments): the cell, its renderer and
the app. The only console module besides the other ``composition*`` modules that may import
:mod:`sim`.

The cell is the workspace's simulated cell served by the workspace's cell server
(:mod:`console.composition_server`; started detached when none runs; on first use it writes
the default ``cell.yaml``, the example behaviours and their skills), unless
``$CELL_CONSOLE_CELL=fake`` asks for the engine's scripted fake cell (instant start, no
physics; used by the pseudo-terminal test). When the simulation cannot be imported the console
uses the fake cell and says so in its title.
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any, cast

import yaml

from engine.fake import default_fake_cell
from engine.ports import Cell
from engine.workspace import Workspace, open_workspace

#: Environment variable choosing the console's cell: ``sim`` (default) or ``fake``.
CELL_VAR = "CELL_CONSOLE_CELL"


def _sim_factory(root: Path) -> Callable[[], Cell]:
    def make() -> Cell:
        from .composition_server import start_server

        # The simulation runs in the cell server's process, never in the console's: connect
        # to the workspace's server, starting a detached one on first use (which does what
        # `cell init` does when the workspace is new).
        return cast(Cell, start_server(root))

    return make


def render_sim(cell: Cell, out: Path) -> None:
    """PNG picture of a simulated cell (TinyRenderer, 160x120)."""
    snapshot = getattr(cell, "snapshot", None)
    if snapshot is None:
        raise RuntimeError("this cell cannot draw itself")
    snapshot(out, width=160, height=120)


def cell_setup(ws: Workspace, kind: str | None = None
               ) -> tuple[Callable[[], Cell], Callable[[Cell, Path], None] | None, str]:
    """``(cell_factory, renderer, label)`` for the workspace; ``kind`` ``sim`` or ``fake``
    (default ``$CELL_CONSOLE_CELL`` or ``sim``)."""
    kind = kind or os.environ.get(CELL_VAR, "sim")
    if kind == "fake":
        return default_fake_cell, None, "fake cell"
    if importlib.util.find_spec("pybullet") is None:   # the server would need it
        return default_fake_cell, None, "fake cell (simulation not available)"
    return _sim_factory(ws.root), render_sim, "simulated cell"


def plot_layout(params: dict[str, Any], result: dict[str, Any], out: Path) -> None:
    """PNG of a layout solution, drawn by a separate Python process (matplotlib holds the GIL
    for hundreds of milliseconds; the console must stay responsive)."""
    source = Path(str(params.get("source", "")))
    with tempfile.TemporaryDirectory() as tmp:
        problem = source if source.is_file() else Path(tmp) / "problem.yaml"
        if not source.is_file():
            problem.write_text(yaml.safe_dump(params["problem"]), encoding="utf-8")
        solution = Path(tmp) / "solution.json"
        solution.write_text(json.dumps(result), encoding="utf-8")
        done = subprocess.run([sys.executable, "-m", "console.composition_tui", "plot-layout",
                               str(problem), str(solution), str(out)], capture_output=True,
                              text=True, timeout=120)
    if done.returncode != 0:
        raise RuntimeError((done.stderr.strip().splitlines() or ["plot failed"])[-1])


def accept_layout(ws: Workspace, job_id: str, result: dict[str, Any]) -> str:
    """Make a layout job's solution the cell's: write it to ``<ws>/layouts/JOB.json`` and point
    ``hexapods.solution`` of ``<ws>/cell.yaml`` at it (the cell uses it when it is next
    built). Returns what was done, for the operator."""
    layouts = ws.root / "layouts"
    layouts.mkdir(parents=True, exist_ok=True)
    path = layouts / f"{job_id}.json"
    path.write_text(json.dumps(result, indent=1), encoding="utf-8")
    config = ws.root / "cell.yaml"
    if not config.is_file():
        from sim.cell.config import config_yaml

        config.write_text(config_yaml(), encoding="utf-8")
    data = yaml.safe_load(config.read_text(encoding="utf-8")) or {}
    data.setdefault("hexapods", {})["solution"] = str(path.relative_to(ws.root))
    tmp = config.with_suffix(".yaml.tmp")
    tmp.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    os.replace(tmp, config)
    return f"layout of job {job_id} accepted: {path.name} in cell.yaml (restart to rebuild)"


def job_extras(kind: str) -> dict[str, Any]:
    """Services of the Jobs and Sequences screens (layout jobs need :mod:`sim`)."""
    from importlib.resources import files

    from .composition_jobs import submit_layout

    problem = files("sim.cell") / "data" / "headlights_problem.yaml"
    return {"submit_layout": submit_layout, "plot_layout": plot_layout,
            "accept_layout": accept_layout, "default_problem": str(problem),
            "run_cell": "fake" if kind.startswith("fake") else "sim"}


def build_app(home: str | None = None, kind: str | None = None, **kwargs: Any) -> Any:
    """The console app on the workspace ``home`` (see :func:`console.tui.app.make_app`)."""
    from .tui.app import make_app

    ws = open_workspace(home)
    factory, renderer, label = cell_setup(ws, kind)
    extras = {**job_extras(label), **kwargs.pop("extras", {})}
    kwargs.setdefault("freeze_gc", True)
    return make_app(ws, factory, renderer=renderer, cell_label=label, extras=extras, **kwargs)


def run_console(home: str | None = None) -> None:
    """Open the console in this terminal (refuses without one: use the subcommands)."""
    if not (sys.stdin.isatty() and sys.stdout.isatty()):
        raise SystemExit("cell: the console needs a terminal (over SSH: ssh -t HOST cell); "
                         "without one use the subcommands, see `cell --help`")
    build_app().run()


def _plot_layout_main(problem: str, solution: str, out: str) -> None:
    from sim.layout.plots import plot_layout as draw
    from sim.layout.problem import load_problem
    from sim.layout.solution import LayoutSolution

    sol = LayoutSolution.from_dict(json.loads(Path(solution).read_text(encoding="utf-8")))
    draw(load_problem(Path(problem)), sol, Path(out))


def save_screens(out_dir: Path) -> list[Path]:
    """SVG screenshots of the five screens (80x24, simulated cell) for the README: a mark and
    a recording taught, the example behaviours, a finished layout job (the shipped headlight
    solution, finished through the job queue) and the cell's picture."""
    import asyncio
    import shutil
    from importlib.resources import files

    from engine.jobs import JobQueue

    out_dir.mkdir(parents=True, exist_ok=True)
    saved: list[Path] = []
    with tempfile.TemporaryDirectory() as tmp:
        home = Path(tmp) / "ws"
        app = build_app(str(home), "sim", user="operator")
        beh = app.ctx.workspace.behaviours_dir
        beh.mkdir(parents=True, exist_ok=True)
        for f in files("engine.behaviours.examples").iterdir():
            if f.name.endswith(".yaml"):
                shutil.copy(str(f), beh / f.name)
        queue = JobQueue(app.ctx.store.db)
        extras = job_extras("sim")
        job = extras["submit_layout"](queue, extras["default_problem"])
        claim = queue.pick("docs")
        solution = files("sim.cell") / "data" / "headlights_solution.json"
        if claim is not None:
            queue.report(claim, {"t": 0.0, "iteration": 42, "objective": 0.0123,
                                 "violation": 1e-9, "fraction": 1.0})
            queue.finish(claim, "succeeded", result=json.loads(solution.read_text()))
        extras["submit_layout"](queue, extras["default_problem"])

        async def go() -> None:
            async with app.run_test(size=(80, 24)) as pilot:
                while app.snapshot is None:
                    await pilot.pause(0.05)
                await pilot.press("1", "a")
                await pilot.press("r")
                for key in ["right"] * 8 + ["full_stop"] + ["left"] * 6:
                    await pilot.press(key)
                    await pilot.pause(0.05)
                await pilot.pause(0.5)
                await pilot.press("r")
                await pilot.pause(0.5)
                await pilot.press("ctrl+s")
                await pilot.pause(0.3)
                await pilot.press(*"approach_x07", "enter")
                await app.workers.wait_for_complete()
                await pilot.pause(1.0)
                await pilot.press("f2")
                await pilot.pause(1.0)
                await pilot.press("f1", "up", "ctrl+s")
                await pilot.pause(0.3)
                await pilot.press(*"above_x07", "enter")
                await pilot.pause(1.0)
                shots: list[tuple[str, list[str]]] = [("teach", [])]
                shots += [("skills", ["f2"]), ("sequences", ["f3"]), ("jobs", ["f4", "down", "v"]),
                          ("cell", ["f5", "s"])]
                for name, keys in shots:
                    for k in keys:
                        await pilot.press(k)
                        await pilot.pause(1.5)
                    await app.workers.wait_for_complete()
                    await pilot.pause(3.0 if name in ("jobs", "cell") else 1.0)
                    saved.append(Path(app.save_screenshot(f"{name}.svg", path=str(out_dir))))

        try:
            asyncio.run(go())
        finally:
            from .composition_server import stop_server

            stop_server(home)
        del job
    return saved


if __name__ == "__main__":
    if len(sys.argv) == 5 and sys.argv[1] == "plot-layout":
        _plot_layout_main(*sys.argv[2:5])
    elif len(sys.argv) == 3 and sys.argv[1] == "screenshots":
        for p in save_screens(Path(sys.argv[2])):
            print(p)
    else:
        raise SystemExit("usage: python -m console.composition_tui plot-layout PROBLEM "
                         "SOLUTION OUT.png | screenshots OUT_DIR")
