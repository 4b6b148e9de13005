"""Plot of a skill's motion (textual-plotext): coordinates against time, or the speed profile."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from textual_plotext import PlotextPlot

FloatArray = NDArray[np.float64]


class SkillPlot(PlotextPlot):
    """Line plot of ``y`` (K, d) against ``t`` (K,); call :meth:`show` with the data."""

    DEFAULT_CSS = """
    SkillPlot { height: 1fr; min-height: 6; }
    """

    def show(self, title: str, t: FloatArray, y: FloatArray, labels: list[str],
             ylabel: str = "") -> None:
        """Draw one line per column of ``y`` (decimated to at most 200 points)."""
        plt = self.plt
        plt.clear_data()
        plt.clear_figure()
        step = max(1, t.size // 200)
        tt = t[::step].tolist()
        yy = np.atleast_2d(y.T).T[::step]
        for j in range(yy.shape[1]):
            plt.plot(tt, yy[:, j].tolist(), label=labels[j] if j < len(labels) else None)
        plt.title(title)
        plt.xlabel("t [s]")
        if ylabel:
            plt.ylabel(ylabel)
        self.refresh()

    def show_message(self, text: str) -> None:
        """An empty plot with a title."""
        plt = self.plt
        plt.clear_data()
        plt.clear_figure()
        plt.title(text)
        self.refresh()
