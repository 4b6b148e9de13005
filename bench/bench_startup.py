"""Benchmark of start-up (issue 13): does the command line answer at once?

Run with::

    .venv/bin/python bench/bench_startup.py [--rounds 9] [--quick] [--no-console] [--no-fail]
                                            [--out RESULT.json]

Figures (wall clock from spawning the process to its exit; medians over ``--rounds`` rounds,
the commands alternating within each round, in a rotating order, so that a change of load
hits all of them alike):

* ``python -c pass`` -- the bare interpreter of this environment: the **baseline** every goal
  is measured against, in the same run;
* ``python -c "import numpy"`` -- for reference (not a goal);
* ``cell --help`` -- goal: within 0.25 s of the baseline;
* ``cell skills ls`` on a store of 1,000 AL-DMP skills (the payloads of
  :mod:`bench.bench_store`) -- goal: within 0.5 s of the baseline;
* the console (``cell`` with no arguments in an 80x24 pseudo-terminal, the simulated cell):
  seconds to the first frame (goal <= 1.5 s) and to the first live robot state, the Robot
  panel showing the served cell (goal <= 3 s), measured by :func:`bench_tui.pty_figures` --
  on a fresh workspace (the first start writes the example cell and teaches its skills, not a
  goal) and again on the same workspace, as an operator opens it every day (the goals); with
  the CPU time the console process used until its first frame.
  ``--no-console`` skips them.

The goals are stated for a quiet machine: the load averages before and after are printed with
the CPU count; on a loaded machine every figure grows, the baseline too. The CPU time (user +
system) of each command is printed beside its wall clock: it changes much less with the load
and is what a quiet machine's wall clock comes close to. Each command's exit
status is checked. It exits with status 1 when a goal fails (``--no-fail``: never).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

BENCH_DIR = Path(__file__).resolve().parent
ROOT = BENCH_DIR.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(BENCH_DIR))

#: Allowed seconds above the bare interpreter (``python -c pass``), per command.
GOALS_OVER_BASELINE_S = {"cell --help": 0.25, "cell skills ls (1,000 skills)": 0.5}
#: Console goals in seconds (absolute; the next start on an existing workspace).
CONSOLE_GOALS_S = {"startup_s": 1.5, "live_s": 3.0}
#: Skills in the listed store.
N_SKILLS = 1000


def _cell_exe() -> str:
    exe = Path(sys.executable).with_name("cell")
    if not exe.exists():
        raise SystemExit(f"bench_startup: expected the cell command next to {sys.executable}, "
                         "found none; install the project (make bench does)")
    return str(exe)


def _load() -> str:
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


def fill_store(home: Path, n: int) -> None:
    """A workspace at ``home`` whose store holds ``n`` AL-DMP skills (one bulk write)."""
    import numpy as np
    from bench_store import payload_like, template_payload

    from engine.store import Skill, SkillStore
    from engine.workspace import open_workspace

    store = SkillStore(open_workspace(str(home)).store_dir)
    rng = np.random.default_rng(0)
    template = template_payload()
    store.put_many([Skill(f"skill_{i:05d}", "aldmp", payload_like(template, rng))
                    for i in range(n)])
    if len(store.names()) != n:
        raise RuntimeError(f"expected {n} skills in the benchmark store, got "
                           f"{len(store.names())}")


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def time_once(argv: Sequence[str], env: dict[str, str]) -> tuple[float, float]:
    """``(wall, cpu)`` seconds of ``argv`` from spawning to exit: wall clock, and the CPU time
    (user + system) the process used, which other load changes much less (output discarded;
    it must exit 0)."""
    cpu0 = _children_cpu()
    t0 = time.perf_counter()
    proc = subprocess.run(list(argv), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                          env=env, check=False)
    seconds = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)} exited with {proc.returncode}: "
                           f"{proc.stderr.decode(errors='replace')[-500:]}")
    return seconds, _children_cpu() - cpu0


def command_figures(commands: dict[str, list[str]], rounds: int, env: dict[str, str]
                    ) -> dict[str, dict[str, Any]]:
    """Times of every command over ``rounds`` rounds (one warm-up round not counted)."""
    names = list(commands)
    for name in names:                       # warm-up: page cache, .pyc files
        time_once(commands[name], env)
    times: dict[str, list[float]] = {name: [] for name in names}
    cpus: dict[str, list[float]] = {name: [] for name in names}
    for r in range(rounds):
        order = names[r % len(names):] + names[:r % len(names)]
        for name in order:
            wall, cpu = time_once(commands[name], env)
            times[name].append(wall)
            cpus[name].append(cpu)
    return {name: {"median_s": statistics.median(ts), "min_s": min(ts), "max_s": max(ts),
                   "cpu_median_s": statistics.median(cpus[name]), "times_s": ts}
            for name, ts in times.items()}


def console_figures(presses: int) -> list[dict[str, Any]]:
    """First frame and first live state of the console on the simulated cell: a fresh
    workspace, then the same workspace again (see the module docstring)."""
    from bench_tui import pty_figures

    out = []
    with tempfile.TemporaryDirectory() as tmp:
        home = Path(tmp) / "ws"
        for start in ("first start, fresh workspace", "next start"):
            fig = pty_figures("sim", presses, home)
            fig["start"] = start
            out.append(fig)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--rounds", type=int, default=9, help="timed rounds (default 9)")
    parser.add_argument("--quick", action="store_true", help="3 rounds, 100 skills")
    parser.add_argument("--no-console", action="store_true", help="skip the console figures")
    parser.add_argument("--no-fail", action="store_true", help="always exit 0")
    parser.add_argument("--out", type=Path, default=BENCH_DIR / "out" / "startup.json")
    args = parser.parse_args(argv)
    rounds = 3 if args.quick else args.rounds
    n_skills = 100 if args.quick else N_SKILLS
    load_before = _load()
    result: dict[str, Any] = {"quick": args.quick, "rounds": rounds, "n_skills": n_skills,
                              "cpus": os.cpu_count(), "load_before": load_before}
    cell = _cell_exe()
    ls_name = f"cell skills ls ({n_skills:,} skills)"
    with tempfile.TemporaryDirectory() as tmp:
        home = Path(tmp) / "ws"
        fill_store(home, n_skills)
        env = {**os.environ, "CELL_HOME": str(home), "COLUMNS": "80"}
        commands = {
            "python -c pass": [sys.executable, "-c", "pass"],
            "python -c 'import numpy'": [sys.executable, "-c", "import numpy"],
            "cell --help": [cell, "--help"],
            ls_name: [cell, "skills", "ls"],
        }
        figures = command_figures(commands, rounds, env)
    result["commands"] = figures
    result["console"] = [] if args.no_console else console_figures(3)
    result["load_after"] = _load()

    base = figures["python -c pass"]["median_s"]
    goals: list[tuple[str, float, float, str]] = []
    for name, over in GOALS_OVER_BASELINE_S.items():
        key = ls_name if name.startswith("cell skills ls") else name
        goals.append((f"{key} - baseline", figures[key]["median_s"] - base, over, "s"))
    for fig in result["console"]:
        if fig["start"] == "next start":
            goals.append(("console: first frame (next start)", fig["startup_s"],
                          CONSOLE_GOALS_S["startup_s"], "s"))
            goals.append(("console: first live robot state (next start)", fig["live_s"],
                          CONSOLE_GOALS_S["live_s"], "s"))

    print(f"\nStart-up benchmark: medians of {rounds} rounds, {os.cpu_count()} CPUs, load "
          f"average (1/5/15 min) before {load_before}, after {result['load_after']}")
    print(f"{'command':<36} {'median':>8} {'min':>8} {'max':>8} {'- baseline':>11} "
          f"{'CPU':>7}")
    for name, fig in figures.items():
        print(f"{name:<36} {fig['median_s']:>7.3f}s {fig['min_s']:>7.3f}s "
              f"{fig['max_s']:>7.3f}s {fig['median_s'] - base:>+10.3f}s "
              f"{fig['cpu_median_s']:>6.3f}s")
    for fig in result["console"]:
        print(f"console ({fig['cell']} cell, {fig['start']}): first frame "
              f"{fig['startup_s']:.2f} s (console CPU {fig['startup_cpu_s']:.2f} s), "
              f"first live robot state {fig['live_s']:.2f} s")
    print(f"\n{'goal':<52} {'value':>8} {'goal':>8}  status")
    failed = False
    result["goals"] = []
    for name, value, goal, unit in goals:
        ok = value <= goal
        failed |= not ok
        status = "PASS" if ok else "FAIL"
        result["goals"].append({"name": name, "value": value, "goal": goal, "unit": unit,
                                "status": status})
        print(f"{name:<52} {value:>7.3f}{unit} {goal:>7.2f}{unit}  {status}")
    print("(goals hold on a quiet machine; compare the load average with the CPU count)")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1), encoding="utf-8")
    return 0 if args.no_fail or not failed else 1


if __name__ == "__main__":
    sys.exit(main())
