"""Run every benchmark script ``bench/bench_*.py`` that exists, each in its own subprocess.

Known benchmarks run in this order (others that exist follow alphabetically): ``skills``,
``demos``, ``store``, ``layout``, ``layout_collisions``, ``startup``. Each script prints its
own tables straight to this terminal and exits non-zero when one of its goals fails; this
runner then exits non-zero too, after running the rest.

Usage: ``python bench/run.py [--only NAME ...] [--quick] [--no-fail]``
(``make bench`` runs ``python bench/run.py``.)
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

BENCH_DIR = Path(__file__).resolve().parent
ORDER = ("skills", "demos", "store", "layout", "layout_collisions", "startup")


def available() -> list[str]:
    """Names ``X`` of the scripts ``bench/bench_X.py``, known ones first."""
    found = {p.stem.removeprefix("bench_") for p in BENCH_DIR.glob("bench_*.py")}
    return [n for n in ORDER if n in found] + sorted(found.difference(ORDER))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="+", metavar="NAME",
                        help="run only these benchmarks (e.g. skills store)")
    parser.add_argument("--quick", action="store_true", help="pass --quick (small sizes)")
    parser.add_argument("--no-fail", action="store_true",
                        help="pass --no-fail and always exit 0")
    args = parser.parse_args(argv)

    names = available()
    if args.only:
        unknown = [n for n in args.only if n not in names]
        if unknown:
            parser.error(f"unknown benchmark(s) {unknown}; available: {names}")
        names = [n for n in names if n in args.only]
    if not names:
        print("no benchmark scripts bench/bench_*.py found")
        return 0
    flags = (["--quick"] if args.quick else []) + (["--no-fail"] if args.no_fail else [])
    results: list[tuple[str, int, float]] = []
    for name in names:
        script = BENCH_DIR / f"bench_{name}.py"
        # Pass only the flags a script declares, so one without --quick still runs.
        source = script.read_text(encoding="utf-8")
        used = [f for f in flags if f'"{f}"' in source]
        print(f"=== {name}: {script.name} {' '.join(used)}".rstrip(), flush=True)
        for f in sorted(set(flags) - set(used)):
            print(f"    ({script.name} does not accept {f}; running without it)", flush=True)
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, str(script), *used], check=False)
        results.append((name, proc.returncode, time.perf_counter() - t0))
        print(flush=True)

    print("=== summary")
    width = max(len(n) for n, _, _ in results)
    for name, code, seconds in results:
        status = "ok" if code == 0 else f"FAILED (exit {code})"
        print(f"  {name:<{width}}  {status:<18} {seconds:7.1f} s")
    failed = [n for n, code, _ in results if code != 0]
    if failed and not args.no_fail:
        print(f"{len(failed)} benchmark(s) failed: {', '.join(failed)}")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
