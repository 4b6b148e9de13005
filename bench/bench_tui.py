"""Benchmark of the operator console (issue 7): start-up, key latency, frame time under load.

Run with::

    .venv/bin/python bench/bench_tui.py [--quick] [--no-fail] [--out RESULT.json]

Figures:

* ``start-up to first frame`` -- the real ``cell`` command (no arguments) in a pseudo-terminal
  (80x24, xterm-256color) on a fresh workspace: seconds from spawning the process to the Teach
  screen's footer on the terminal (goal <= 1.5 s), with the fake cell and with the simulated
  cell (the simulation is built on a worker thread after the first frame);
* ``key press to screen update`` -- in the same terminal, button A (``a``) pressed N times:
  milliseconds from writing the key to the terminal to the press appearing in the console's
  output (a new capture row), median and max (goal <= 50 ms, median);
* ``frame time under load`` -- the console on the simulated cell (in-process, headless, 80x24)
  while a layout job runs in a ``cell worker`` process and a sequence runs in a ``cell run``
  process, with an operator guiding the arm from the keyboard (a key every 100 ms) and
  switching screens: the event loop's stall per 10 ms probe tick (the longest time no frame
  could be drawn) and the rendering time of each screen refresh, after a 2 s warm-up in
  which the three processes start (reported separately); goal: no frame slower than 100 ms.

It exits with status 1 when a goal fails (``--no-fail``: never).
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import pexpect

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

GOALS = {"startup_s": 1.5, "key_ms": 50.0, "frame_ms": 100.0}
#: Niceness of the load processes (``--load-nice``; the worker's systemd unit may set Nice=).
LOAD_NICE = 0
#: Seconds after the cell connected during which the load processes start (not measured).
WARMUP_S = 2.0


def _cell_exe() -> str:
    exe = Path(sys.executable).with_name("cell")
    return str(exe) if exe.exists() else (shutil.which("cell") or "cell")


def _env(home: Path, kind: str) -> dict[str, str]:
    return {**os.environ, "CELL_HOME": str(home), "CELL_CONSOLE_CELL": kind,
            "TERM": "xterm-256color", "TEXTUAL_ANIMATIONS": "none"}


def _stop_server(home: Path) -> None:
    """Stop the cell server the console started for a temporary workspace."""
    from console.cell_server import stop_server

    with contextlib.suppress(Exception):
        stop_server(home)


def _drain(child: pexpect.spawn, quiet: float = 0.15) -> None:
    """Read until the console is quiet for ``quiet`` s, and forget what was read."""
    while True:
        try:
            child.read_nonblocking(100000, timeout=quiet)
        except (pexpect.TIMEOUT, pexpect.EOF):
            break
    child.buffer = ""


ANSI = re.compile(r"\x1b\[[0-9;?]*[A-Za-z]|\x1b[()][A-Za-z0-9]|\x1b[>=]")


def _wait_row(child: pexpect.spawn, n: int, timeout: float = 5.0) -> None:
    """Read the terminal until the capture buffer shows row ``n`` (``n  mark [``)."""
    pattern = re.compile(rf"(^|\s){n}\s+mark \[")
    text = ""
    end = time.perf_counter() + timeout
    while not pattern.search(ANSI.sub("", text)):
        if time.perf_counter() > end:
            raise TimeoutError(f"capture {n} did not appear")
        try:
            text += child.read_nonblocking(100000, timeout=0.5)
        except pexpect.TIMEOUT:
            continue


def _cpu_seconds(pid: int) -> float:
    """User + system CPU seconds process ``pid`` used so far (Linux ``/proc``; NaN elsewhere)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return float("nan")
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def pty_figures(kind: str, presses: int, home: Path | None = None) -> dict[str, Any]:
    """Start-up (first frame, first live robot state) and key latency of the real ``cell`` in
    a pseudo-terminal, on a fresh workspace or on ``home`` (its server is stopped after)."""
    with tempfile.TemporaryDirectory() as tmp:
        ws = home if home is not None else Path(tmp) / "ws"
        t0 = time.perf_counter()
        child = pexpect.spawn(_cell_exe(), [], env=_env(ws, kind),
                              dimensions=(24, 80), encoding="utf-8", timeout=30)
        child.delaybeforesend = None          # pexpect sleeps 50 ms before each send by default
        try:
            child.expect("Grav")             # the Teach footer: the first frame
            startup = time.perf_counter() - t0
            startup_cpu = _cpu_seconds(child.pid)  # the console's own CPU time until then
            child.expect("cell")              # title with the cell label
            child.expect("in control")        # the control lease is taken: keys act
            child.expect("braked", timeout=120)  # the cell is connected: the Robot panel shows it
            live = time.perf_counter() - t0       # first live robot state on the screen
            time.sleep(0.5)
            _drain(child)
            lat = []
            for n in range(1, presses + 1):
                _drain(child, 0.1)
                t1 = time.perf_counter()
                child.send("a")
                _wait_row(child, n)
                lat.append(1000.0 * (time.perf_counter() - t1))
                time.sleep(0.1)
            child.send("\x11")
            child.expect(pexpect.EOF, timeout=10)
        finally:
            child.close(force=True)
            _stop_server(ws)
    return {"cell": kind, "startup_s": startup, "startup_cpu_s": startup_cpu, "live_s": live,
            "key_ms_median": statistics.median(lat),
            "key_ms_max": max(lat), "key_ms_p90": sorted(lat)[int(0.9 * (len(lat) - 1))],
            "presses": presses}


def _start_load(home: Path) -> tuple[list[subprocess.Popen[bytes]], str]:
    """A layout job in a ``cell worker`` and a sequence in ``cell run`` (both detached)."""
    from console.composition.layout import submit_layout
    from console.composition.tui import job_extras
    from engine.jobs import JobQueue
    from engine.store import SkillStore

    store = SkillStore(home / "store")
    problem = job_extras("sim")["default_problem"]
    job = submit_layout(JobQueue(store.db), problem)
    log = (home / "load.log").open("wb")
    nice = ["nice", "-n", str(LOAD_NICE)] if LOAD_NICE else []
    procs = [subprocess.Popen([*nice, _cell_exe(), "worker", "--home", str(home)], stdout=log,
                              stderr=subprocess.STDOUT, start_new_session=True)]
    beh = home / "behaviours"
    beh.mkdir(parents=True, exist_ok=True)
    (beh / "wait_loop.yaml").write_text(
        "behaviour: wait_loop\ndescription: a long wait\noutcomes: [finished, failed]\n"
        "states:\n  rest:\n    type: wait\n    args: {seconds: 60}\n"
        "    transitions: {done: finished, failed: failed}\n", encoding="utf-8")
    procs.append(subprocess.Popen([*nice, _cell_exe(), "run", "wait_loop", "--home", str(home),
                                   "--cell", "sim", "--operator", "none"], stdout=log,
                                  stderr=subprocess.STDOUT, start_new_session=True))
    return procs, job.id


def frame_figures(seconds: float) -> dict[str, Any]:
    """Event-loop stalls and refresh times of the console on the sim cell under load."""
    from console.composition.tui import build_app
    from engine.jobs import JobQueue

    with tempfile.TemporaryDirectory() as tmp:
        home = Path(tmp) / "ws"
        app = build_app(str(home), "sim")
        procs, job_id = _start_load(home)
        stalls: list[float] = []
        slow: list[tuple[int, str]] = []
        warm: list[float] = []
        renders: list[float] = []

        async def go() -> dict[str, Any]:
            async with app.run_test(size=(80, 24)) as pilot:
                while app.snapshot is None:
                    await pilot.pause(0.05)
                compositor_cls = type(app.screen._compositor)
                real = compositor_cls.render_update

                def timed(self: Any, *a: Any, **k: Any) -> Any:
                    t = time.perf_counter()
                    try:
                        return real(self, *a, **k)
                    finally:
                        ms = 1000.0 * (time.perf_counter() - t)
                        renders.append(ms)
                        if ms > 50:
                            slow.append((round(ms), type(app.screen).__name__))

                compositor_cls.render_update = timed
                stop = False

                async def probe() -> None:
                    while not stop:
                        t = time.perf_counter()
                        await asyncio.sleep(0.01)
                        ms = 1000.0 * (time.perf_counter() - t - 0.01)
                        stalls.append(ms)
                        if ms > 50:
                            slow.append((round(ms), "stall " + type(app.screen).__name__))

                task = asyncio.ensure_future(probe())
                await pilot.press("1")
                await asyncio.sleep(WARMUP_S)         # the load processes start up
                warm.extend(stalls + renders)
                stalls.clear()
                renders.clear()
                end = time.monotonic() + seconds
                keys = ["right", "right", "left", "full_stop", "right", "comma", "a"]
                i = 0
                screens = ["f1", "f4", "f3", "f1"]
                while time.monotonic() < end:
                    app.simulate_key(keys[i % len(keys)])
                    if i % 25 == 0:
                        app.simulate_key(screens[(i // 25) % len(screens)])
                    i += 1
                    await asyncio.sleep(0.1)
                stop = True
                await task
                compositor_cls.render_update = real
                job = JobQueue(app.ctx.store.db).get(job_id)
                return {"job_state": job.state, "job_progress": job.progress,
                        "keys": i, "slow": slow, "warmup_ms_max": max(warm, default=0.0)}

        try:
            info = asyncio.run(go())
        finally:
            for p in procs:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(p.pid, 15)
            for p in procs:
                try:
                    p.wait(10)
                except subprocess.TimeoutExpired:
                    os.killpg(p.pid, 9)
            _stop_server(home)
    return {"seconds": seconds, "stall_ms_max": max(stalls), "stall_ms_p99":
            sorted(stalls)[int(0.99 * (len(stalls) - 1))], "stall_ms_median":
            statistics.median(stalls), "render_ms_max": max(renders), "render_ms_median":
            statistics.median(renders), "refreshes": len(renders), "probe_ticks": len(stalls),
            **info}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer presses, shorter load")
    parser.add_argument("--no-fail", action="store_true", help="always exit 0")
    parser.add_argument("--out", type=Path, default=ROOT / "bench" / "out" / "tui.json")
    parser.add_argument("--load-nice", type=int, default=0,
                        help="run the worker and the sequence at this niceness")
    parser.add_argument("--only-load", action="store_true", help="skip the terminal figures")
    args = parser.parse_args(argv)
    global LOAD_NICE
    LOAD_NICE = args.load_nice
    presses = 8 if args.quick else 20
    result: dict[str, Any] = {"quick": args.quick, "pty": [], "goals": []}
    for kind in () if args.only_load else ("fake", "sim"):
        r = pty_figures(kind, presses)
        result["pty"].append(r)
    result["load"] = frame_figures(5.0 if args.quick else 15.0)
    result["load"]["load_nice"] = LOAD_NICE
    goals = []
    for r in result["pty"]:
        goals.append((f"start-up to first frame ({r['cell']} cell)", r["startup_s"],
                      GOALS["startup_s"], "s"))
        goals.append((f"key press to screen update, median ({r['cell']} cell)",
                      r["key_ms_median"], GOALS["key_ms"], "ms"))
    goals.append(("slowest frame (loop stall) under job + run load",
                  result["load"]["stall_ms_max"], GOALS["frame_ms"], "ms"))
    goals.append(("slowest screen refresh under load", result["load"]["render_ms_max"],
                  GOALS["frame_ms"], "ms"))
    print("\nConsole benchmark (80x24, xterm-256color)")
    print(f"{'figure':<58} {'value':>9} {'goal':>8}  status")
    failed = False
    for name, value, goal, unit in goals:
        ok = value <= goal
        failed |= not ok
        status = "PASS" if ok else "FAIL"
        result["goals"].append({"name": name, "value": value, "goal": goal, "unit": unit,
                                "status": status})
        print(f"{name:<58} {value:>7.3g}{unit:>2} {goal:>6g}{unit:>2}  {status}")
    for r in result["pty"]:
        print(f"  {r['cell']} cell: key p90 {r['key_ms_p90']:.1f} ms, max "
              f"{r['key_ms_max']:.1f} ms over {r['presses']} presses")
    ld = result["load"]
    print(f"  under load: stall median {ld['stall_ms_median']:.1f} ms, p99 "
          f"{ld['stall_ms_p99']:.1f} ms; refresh median {ld['render_ms_median']:.2f} ms over "
          f"{ld['refreshes']} refreshes; layout job {ld['job_state']}; warm-up max "
          f"{ld['warmup_ms_max']:.0f} ms")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1, default=str), encoding="utf-8")
    return 0 if args.no_fail or not failed else 1


if __name__ == "__main__":
    sys.exit(main())
