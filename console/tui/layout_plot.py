"""A layout job's plot, drawn by a separate Python process (matplotlib holds the GIL for
hundreds of milliseconds; the console must stay responsive)."""

from __future__ import annotations

import json
import subprocess
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml

#: Seconds a plot may take.
PLOT_TIMEOUT = 120.0


def plot_layout_in_process(params: dict[str, Any], result: dict[str, Any], out: Path, *,
                           command: Sequence[str], size: tuple[int, int] | None = None) -> None:
    """PNG ``out`` of a layout job's solution ``result``: ``command PROBLEM SOLUTION OUT
    [COLSxROWS]`` runs with the job's problem file (its ``source`` when it still exists, else
    the stored problem) and the solution as JSON; ``size`` (columns, rows) is the half-block
    picture's size in cells, which the figure's shape follows. Raises RuntimeError with the
    child's last error line."""
    source = Path(str(params.get("source", "")))
    with tempfile.TemporaryDirectory() as tmp:
        problem = source if source.is_file() else Path(tmp) / "problem.yaml"
        if not source.is_file():
            problem.write_text(yaml.safe_dump(params["problem"]), encoding="utf-8")
        solution = Path(tmp) / "solution.json"
        solution.write_text(json.dumps(result), encoding="utf-8")
        shape = [] if size is None else [f"{max(int(size[0]), 1)}x{max(int(size[1]), 1)}"]
        done = subprocess.run([*command, str(problem), str(solution), str(out), *shape],
                              capture_output=True, text=True, timeout=PLOT_TIMEOUT)
    if done.returncode != 0:
        raise RuntimeError((done.stderr.strip().splitlines() or ["plot failed"])[-1])
