"""Result containers, goal checks, timing and formatting shared by the skills benchmarks."""

from __future__ import annotations

import os
import platform
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np


@dataclass
class Goal:
    """One goal of the issue: ``measured <op> threshold``; missing measurements fail."""

    name: str
    measured: float | None
    threshold: float
    op: str  # "<=" or ">="
    unit: str = ""
    note: str = ""
    skipped: bool = False  # an optional comparison (peer not installed): neither pass nor fail

    @property
    def status(self) -> str:
        if self.skipped:
            return "SKIPPED"
        if self.measured is None or not np.isfinite(self.measured):
            return "MISSING"
        ok = self.measured <= self.threshold if self.op == "<=" else \
            self.measured >= self.threshold
        return "PASS" if ok else "FAIL"

    @property
    def target(self) -> str:
        return f"{self.op} {fmt(self.threshold)}{(' ' + self.unit) if self.unit else ''}"

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "measured": self.measured, "threshold": self.threshold,
                "op": self.op, "unit": self.unit, "status": self.status, "note": self.note}


@dataclass
class Section:
    """One benchmark: a table (columns, rows), its goals and free-text notes."""

    name: str
    title: str
    columns: list[str]
    rows: list[dict[str, Any]] = field(default_factory=list)
    goals: list[Goal] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {"title": self.title, "columns": self.columns, "rows": self.rows,
                "goals": [g.to_dict() for g in self.goals], "notes": self.notes}


def fmt(v: Any) -> str:
    """Compact text for a table cell."""
    if v is None:
        return "-"
    if isinstance(v, bool | np.bool_):
        return "yes" if v else "no"
    if isinstance(v, int | np.integer):
        return f"{int(v):,}"
    if isinstance(v, float | np.floating):
        x = float(v)
        if not np.isfinite(x):
            return str(x)
        a = abs(x)
        if a == 0.0:
            return "0"
        if a >= 1000:
            return f"{x:,.0f}"
        if a >= 0.01:
            return f"{x:.3g}"
        return f"{x:.2e}"
    return str(v)


def json_default(o: Any) -> Any:
    """JSON fallback for numpy scalars and arrays."""
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def interleaved_medians(fns: dict[str, Callable[[], Any]], repeats: int, warmup: int = 2
                        ) -> dict[str, float]:
    """Median wall time [s] of each callable, measured in turns (a, b, c, a, b, c, ...).

    Interleaving makes the contenders share the same background load, which matters on a
    busy 2-core machine; ``warmup`` rounds are run first and discarded.
    """
    times: dict[str, list[float]] = {k: [] for k in fns}
    for r in range(warmup + repeats):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            dt = time.perf_counter() - t0
            if r >= warmup:
                times[name].append(dt)
    return {k: statistics.median(v) for k, v in times.items()}


def environment() -> dict[str, Any]:
    """Machine and library versions that the timings depend on."""
    import scipy
    import sklearn
    env: dict[str, Any] = {
        "python": platform.python_version(), "machine": platform.machine(),
        "processor": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
        "numpy": np.__version__, "scipy": scipy.__version__, "sklearn": sklearn.__version__,
        "blas_env": {k: v for k, v in os.environ.items()
                     if k.startswith(("OPENBLAS", "OMP_", "MKL_"))},
    }
    try:
        import movement_primitives
        env["movement_primitives"] = getattr(movement_primitives, "__version__", "?")
    except ImportError:
        env["movement_primitives"] = None
    return env


def missing_piece(exc: BaseException) -> str:
    """A one-line description of a skills module that could not be imported."""
    return f"{type(exc).__name__}: {exc}"


def print_section(console: Any, sec: Section) -> None:
    """One benchmark section as rich tables: its rows, its goals with PASS/FAIL, its notes
    (``console`` is a :class:`rich.console.Console`)."""
    from rich.markup import escape
    from rich.table import Table

    table = Table(title=sec.title, title_justify="left", show_lines=False)
    for col in sec.columns:
        table.add_column(escape(col), justify="left" if col == sec.columns[0] else "right")
    for row in sec.rows:
        table.add_row(*[escape(fmt(row.get(col))) for col in sec.columns])
    console.print(table)
    if sec.goals:
        goals = Table(show_header=True, header_style="bold", box=None, padding=(0, 2))
        for col in ("goal", "measured", "target", "status"):
            goals.add_column(col, justify="left" if col == "goal" else "right")
        for g in sec.goals:
            style = "green" if g.status == "PASS" else "bold red"
            goals.add_row(escape(g.name), fmt(g.measured), escape(g.target),
                          f"[{style}]{g.status}[/]")
        console.print(goals)
    for note in sec.notes:
        console.print(f"  [dim]{escape(note)}[/]")
    console.print()


def write_and_judge(console: Any, out: Path, result: dict[str, Any],
                    goals: list[tuple[str, Goal]], *, no_fail: bool) -> int:
    """Write ``result`` as JSON to ``out`` and say whether every goal is met; the exit status:
    1 when one is not (0 with ``no_fail``), else 0."""
    import json

    from rich.markup import escape

    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1, default=json_default) + "\n")
    console.print(f"results written to {out}")
    failed = [f"{s}: {g.name}" for s, g in goals if g.status != "PASS"]
    if failed:
        console.print(f"[bold red]{len(failed)} goal(s) not met[/]: " + escape("; ".join(failed)))
        return 0 if no_fail else 1
    console.print(f"[green]all {len(goals)} goals met[/]")
    return 0

