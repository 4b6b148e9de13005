"""The README's screenshots: SVGs of the five console screens (80x24, simulated cell).

Run with::

    .venv/bin/python docs/screens/make_screens.py docs/screens

In a temporary workspace: a mark and a recording taught, the example behaviours, a finished
layout job (the shipped headlight solution, finished through the job queue) and the cell's
picture. The console's cell server for that workspace is stopped at the end.
"""

from __future__ import annotations

import asyncio
import json
import shutil
import sys
import tempfile
from importlib.resources import files
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from console.cell_server import stop_server  # noqa: E402
from console.composition.tui import build_app, job_extras  # noqa: E402
from engine.jobs import JobQueue  # noqa: E402

#: (screen, keys pressed before the shot), in the order taken.
SHOTS: list[tuple[str, list[str]]] = [
    ("teach", []), ("skills", ["f2"]), ("sequences", ["f3"]), ("jobs", ["f4", "down", "v"]),
    ("cell", ["f5", "s"])]


def save_screens(out_dir: Path) -> list[Path]:
    """Write ``teach.svg``, ``skills.svg``, ``sequences.svg``, ``jobs.svg`` and ``cell.svg``
    into ``out_dir``; returns their paths."""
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
        extras["submit_layout"](queue, extras["default_problem"])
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
                for name, keys in SHOTS:
                    for k in keys:
                        await pilot.press(k)
                        await pilot.pause(1.5)
                    await app.workers.wait_for_complete()
                    await pilot.pause(3.0 if name in ("jobs", "cell") else 1.0)
                    saved.append(Path(app.save_screenshot(f"{name}.svg", path=str(out_dir))))

        try:
            asyncio.run(go())
        finally:
            stop_server(home)
    return saved


if __name__ == "__main__":
    if len(sys.argv) != 2:
        raise SystemExit("usage: python docs/screens/make_screens.py OUT_DIR")
    for p in save_screens(Path(sys.argv[1])):
        print(p)
