"""``python -m console.composition.layout_plot PROBLEM SOLUTION OUT``: draw a layout solution
(:func:`sim.layout.plots.plot_layout`) into the PNG ``OUT``, in a process of its own
(:func:`console.tui.layout_plot.plot_layout_in_process` starts it)."""

from __future__ import annotations

import sys
from pathlib import Path

from sim.layout.plots import plot_layout
from sim.layout.problem import load_problem
from sim.layout.solution import load_solution


def main(argv: list[str]) -> None:
    """Draw ``argv == [PROBLEM.yaml, SOLUTION.json, OUT.png]``."""
    if len(argv) != 3:
        raise SystemExit("usage: python -m console.composition.layout_plot PROBLEM.yaml "
                         "SOLUTION.json OUT.png")
    problem, solution, out = argv
    plot_layout(load_problem(Path(problem)), load_solution(Path(solution)), Path(out))


if __name__ == "__main__":
    main(sys.argv[1:])
