"""Benchmarks of the motion-skill library (issue 2, "Benchmarks").

1. ``generalisation`` - thesis 4.3.1 replica: leave-one-out LWR generalisation of AL-DMP and
   DMP over 100 synthetic reaches (interior queries), path error on arc length (4.7).
2. ``recognition`` - thesis 4.4 replica: linear one-vs-one SVM on AL-DMP, DMP and B-spline
   features of 805 reaches, tested on original and non-linearly re-timed data.
3. ``speed`` - fit, roll-out, control step, Cartesian fit and roll-out, side by side with
   ``movement_primitives`` (skipped with a note when it is not installed).
4. ``accuracy`` - reproduction of a minimum-jerk demonstration at its own 1 ms step.

Every goal of the issue is a row with a PASS/FAIL status; the script exits with status 1 when
one fails (or a skills piece it needs is missing), unless ``--no-fail``. Results also go to
``bench/out/skills.json`` (``--out``).

Usage: ``python bench/bench_skills.py [--quick] [--no-fail] [--only NAME ...] [--out PATH]``
"""

from __future__ import annotations

import argparse
import shutil
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from rich.console import Console
from rich.markup import escape
from rich.table import Table

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _skills_common as core  # noqa: E402
from _skills_learning import bench_generalisation, bench_recognition  # noqa: E402
from _skills_speed import bench_accuracy, bench_speed  # noqa: E402

FloatArray = NDArray[np.float64]
SECTIONS = ("generalisation", "recognition", "speed", "accuracy")
DEFAULT_OUT = Path(__file__).resolve().parent / "out" / "skills.json"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small sizes, for smoke tests")
    parser.add_argument("--no-fail", action="store_true", help="exit 0 even if a goal fails")
    parser.add_argument("--only", nargs="+", choices=SECTIONS, default=list(SECTIONS),
                        help="run only these benchmarks")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="JSON result file")
    parser.add_argument("--seed", type=int, default=20180314, help="seed of the data sets")
    args = parser.parse_args(argv)

    width = max(100, shutil.get_terminal_size((140, 40)).columns)
    console = Console(width=width)
    runners: dict[str, Callable[[np.random.Generator, bool], core.Section]] = {
        "generalisation": bench_generalisation,
        "recognition": bench_recognition,
        "speed": bench_speed,
        "accuracy": bench_accuracy,
    }
    sections: list[core.Section] = []
    for name in args.only:
        rng = np.random.default_rng([args.seed, SECTIONS.index(name)])
        sec = runners[name](rng, args.quick)
        core.print_section(console, sec)
        sections.append(sec)

    all_goals = [(s.name, g) for s in sections for g in s.goals]
    summary = Table(title="Skills benchmark goals" + (" (--quick sizes)" if args.quick else ""),
                    title_justify="left")
    for col in ("benchmark", "goal", "measured", "target", "status"):
        summary.add_column(col, justify="left" if col in ("benchmark", "goal") else "right")
    for sname, g in all_goals:
        style = "green" if g.status == "PASS" else "bold red"
        summary.add_row(sname, escape(g.name), core.fmt(g.measured), escape(g.target),
                        f"[{style}]{g.status}[/]")
    console.print(summary)

    result: dict[str, Any] = {
        "quick": args.quick, "seed": args.seed, "environment": core.environment(),
        "sections": {s.name: s.to_dict() for s in sections},
    }
    return core.write_and_judge(console, args.out, result, all_goals, no_fail=args.no_fail)


if __name__ == "__main__":
    sys.exit(main())
