"""Compare this tree's speed with another checkout's, one after the other on this machine.

A refactoring must not make the cell slower. This runs the benchmarks that measure what an
operator and a run feel -- key latency and start-up of the console (``bench_tui``), the behaviour
engine's transition and tick (``bench_behaviours``), the skill store (``bench_store``) and the
simulated cell's real-time factor (``bench_sim``) -- from both trees, alternating
(base, this, this, base, ... for ``--rounds``), and prints one table with the median of each
figure per tree and the change. The load average before and after is printed; on a shared
machine compare the figures of one run only.

Usage::

    git worktree add --detach ../before COMMIT
    .venv/bin/python bench/compare.py --base ../before [--rounds 2] [--only tui sim]
        [--tolerance 10] [--no-fail]

Each benchmark runs in a subprocess of this interpreter with ``PYTHONPATH`` set to the tree
and the tree as working directory, so the base's own code and benchmark scripts are used. A
figure worse by more than ``--tolerance`` percent fails (exit 1; ``--no-fail``: never).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Figure:
    """One figure of a benchmark's JSON result; ``higher`` is True when more is better."""

    name: str
    unit: str
    read: Callable[[dict[str, Any]], float]
    higher: bool = False


def _fig(rows: list[dict[str, Any]], name: str, key: str = "median_ms") -> float:
    return float(next(r[key] for r in rows if r["name"] == name))


def _pty(doc: dict[str, Any], cell: str, key: str) -> float:
    return float(next(r[key] for r in doc["pty"] if r["cell"] == cell))


#: benchmark -> (script arguments after the output flag, output flag, figures)
BENCHMARKS: dict[str, tuple[list[str], str, list[Figure]]] = {
    "tui": (["--no-fail"], "--out", [
        Figure("console start-up, fake cell", "s", lambda d: _pty(d, "fake", "startup_s")),
        Figure("console start-up, simulated cell", "s", lambda d: _pty(d, "sim", "startup_s")),
        Figure("key latency median, fake cell", "ms",
               lambda d: _pty(d, "fake", "key_ms_median")),
        Figure("key latency median, simulated cell", "ms",
               lambda d: _pty(d, "sim", "key_ms_median")),
        Figure("slowest frame under load", "ms", lambda d: float(d["load"]["stall_ms_max"])),
    ]),
    "behaviours": (["--no-fail"], "--out", [
        Figure("transition", "ms", lambda d: _fig(d["figures"], "transition")),
        Figure("tick", "ms", lambda d: _fig(d["figures"], "tick")),
        Figure("machine.fire", "ms", lambda d: _fig(d["figures"], "machine.fire")),
        Figure("run start+end", "ms", lambda d: _fig(d["figures"], "run start+end")),
        Figure("validate 200 states", "ms", lambda d: _fig(d["figures"], "validate 200")),
    ]),
    "store": (["--no-fail", "--sizes", "1000", "--repeat", "50"], "--out", [
        Figure("store get, 1000 skills", "ms",
               lambda d: float(d["results"]["1000"]["get"]["median"])),
        Figure("store put, 1000 skills", "ms",
               lambda d: float(d["results"]["1000"]["put"]["median"])),
        Figure("store names, 1000 skills", "ms",
               lambda d: float(d["results"]["1000"]["names"]["median"])),
    ]),
    "sim": (["--no-fail", "--quick"], "--json", [
        Figure("sim RTF, free-space line", "x",
               lambda d: float(d["free_space"]["cartesian"]["total_rtf"]), higher=True),
        Figure("sim RTF, rail push", "x", lambda d: float(d["rail_push"]["total_rtf"]),
               higher=True),
        Figure("sim RTF, table turn", "x", lambda d: float(d["table_turn"]["total_rtf"]),
               higher=True),
        Figure("sim RTF, hexapod carry", "x", lambda d: float(d["hexapod_carry"]["total_rtf"]),
               higher=True),
        Figure("sim RTF, whole sequence", "x", lambda d: float(d["sequence"]["total_rtf"]),
               higher=True),
    ]),
}


def run_one(tree: Path, name: str, out: Path) -> dict[str, Any]:
    """Run ``bench_<name>.py`` of ``tree`` with that tree's code; its JSON result."""
    args, flag, _ = BENCHMARKS[name]
    env = {k: v for k, v in os.environ.items() if k not in ("COLUMNS", "LINES")}
    env["PYTHONPATH"] = str(tree)
    cmd = [sys.executable, str(tree / "bench" / f"bench_{name}.py"), *args, flag, str(out)]
    for _ in range(2):   # a benchmark that times out once (a cold start) gets a second try
        proc = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True,
                              check=False)
        if proc.returncode == 0 and out.is_file():
            break
        print(f"    bench_{name}.py of {tree} failed once; trying again", flush=True)
    if proc.returncode != 0 or not out.is_file():
        tail = (proc.stdout + proc.stderr).strip().splitlines()[-5:]
        raise SystemExit(f"bench_{name}.py of {tree} failed ({proc.returncode}): "
                         + " | ".join(tail))
    doc: dict[str, Any] = json.loads(out.read_text(encoding="utf-8"))
    return doc


def load() -> str:
    """The 1, 5 and 15 minute load averages."""
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", type=Path, required=True, help="the other checkout")
    parser.add_argument("--rounds", type=int, default=2, help="runs per tree and benchmark")
    parser.add_argument("--only", nargs="+", choices=sorted(BENCHMARKS), default=None)
    parser.add_argument("--tolerance", type=float, default=10.0, help="percent")
    parser.add_argument("--no-fail", action="store_true")
    args = parser.parse_args(argv)
    base = args.base.resolve()
    if not (base / "bench").is_dir():
        parser.error(f"{base} has no bench/ folder: give the root of a checkout")
    names = args.only or list(BENCHMARKS)
    trees = {"base": base, "this": ROOT}
    print(f"base {base}\nthis {ROOT}\nload average before: {load()} ({os.cpu_count()} CPUs)",
          flush=True)
    values: dict[tuple[str, str], list[float]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            for r in range(args.rounds):
                order = ("base", "this") if r % 2 == 0 else ("this", "base")
                for which in order:
                    out = Path(tmp) / f"{name}-{which}-{r}.json"
                    print(f"  {name} round {r + 1}/{args.rounds}: {which}", flush=True)
                    doc = run_one(trees[which], name, out)
                    for fig in BENCHMARKS[name][2]:
                        values.setdefault((fig.name, which), []).append(fig.read(doc))
    print(f"load average after: {load()}\n")
    print(f"{'figure (median of ' + str(args.rounds) + ' runs)':<40} {'base':>10} {'this':>10} "
          f"{'change':>8}  status")
    failed = []
    for name in names:
        for fig in BENCHMARKS[name][2]:
            b = statistics.median(values[(fig.name, "base")])
            t = statistics.median(values[(fig.name, "this")])
            worse = (b - t) / b if fig.higher else (t - b) / b
            ok = worse * 100.0 <= args.tolerance
            if not ok:
                failed.append(fig.name)
            change = (t - b) / b * 100.0
            print(f"{fig.name:<40} {b:>8.3g}{fig.unit:>2} {t:>8.3g}{fig.unit:>2} "
                  f"{change:>+7.1f}%  {'ok' if ok else 'WORSE'}")
    print(f"\nwithin {args.tolerance:g} %: " + ("yes" if not failed else
                                                 "no: " + ", ".join(failed)))
    return 0 if args.no_fail or not failed else 1


if __name__ == "__main__":
    sys.exit(main())
