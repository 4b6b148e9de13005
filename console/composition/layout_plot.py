"""``python -m console.composition.layout_plot PROBLEM SOLUTION OUT [COLSxROWS]``: draw a
layout solution (:func:`sim.layout.plots.plot_layout`) into the PNG ``OUT``, in a process of
its own (:func:`console.tui.layout_plot.plot_layout_in_process` starts it).

``COLSxROWS`` is the size in terminal cells of the half-block picture that shows it: the
figure gets that shape (a cell is two square pixels tall), so the plot fills the space it is
given instead of a letterboxed strip.
"""

from __future__ import annotations

import sys
from pathlib import Path

from sim.layout.plots import plot_layout
from sim.layout.problem import load_problem
from sim.layout.solution import load_solution

#: Height of a figure drawn for a given cell size [in].
FIGURE_HEIGHT = 6.0


def figsize_from_cells(text: str) -> tuple[float, float]:
    """Figure size [in] of the shape of a ``COLSxROWS`` half-block picture (``"74x16"``).

    Raises
    ------
    SystemExit
        When ``text`` is not two positive integers joined by ``x``.
    """
    try:
        cols, rows = (int(v) for v in text.lower().split("x"))
        if cols < 1 or rows < 1:
            raise ValueError
    except ValueError:
        raise SystemExit(f"Expected a size COLSxROWS (e.g. 74x16), got {text!r}") from None
    aspect = min(max(cols / (2.0 * rows), 0.25), 8.0)
    return FIGURE_HEIGHT * aspect, FIGURE_HEIGHT


def main(argv: list[str]) -> None:
    """Draw ``argv == [PROBLEM.yaml, SOLUTION.json, OUT.png[, COLSxROWS]]``."""
    if len(argv) not in (3, 4):
        raise SystemExit("usage: python -m console.composition.layout_plot PROBLEM.yaml "
                         "SOLUTION.json OUT.png [COLSxROWS]")
    problem, solution, out = argv[:3]
    figsize = figsize_from_cells(argv[3]) if len(argv) == 4 else None
    plot_layout(load_problem(Path(problem)), load_solution(Path(solution)), Path(out),
                figsize=figsize)


if __name__ == "__main__":
    main(sys.argv[1:])
