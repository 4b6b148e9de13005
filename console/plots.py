"""Figures of stored skills (matplotlib, Agg backend: no display needed, works over SSH)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from engine.demonstration import Demonstration
from skills.arclength import speeds_and_arc_length

FloatArray = NDArray[np.float64]


def plot_skill(out: Path, name: str, kind: str, t: FloatArray, y: FloatArray,
               columns: list[str], demo: Demonstration | None) -> None:
    """Write a PNG: every coordinate of the demonstration (dashed, when stored) and of the
    reproduction (solid) against time and, for an AL-DMP, the speed profile ``||dy/dt||`` of
    both (the time law of 3.3.2).

    Parameters
    ----------
    out : Path
        PNG file to write.
    name, kind : str
        Used in the title.
    t : ndarray, shape (K,)
        Reproduction time stamps [s].
    y : ndarray, shape (K, d)
        Reproduction samples, columns named by ``columns``.
    demo : Demonstration or None
        The demonstration stored with the skill.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with_speed = kind == "aldmp" and t.size >= 2
    fig, axes = plt.subplots(2 if with_speed else 1, 1, figsize=(9, 7 if with_speed else 4.5),
                             squeeze=False)
    ax = axes[0, 0]
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for j, col in enumerate(columns):
        c = colours[j % len(colours)]
        ax.plot(t, y[:, j], color=c, label=col)
        if demo is not None and j < demo.y.shape[1]:
            ax.plot(demo.t - demo.t[0], demo.y[:, j], color=c, linestyle="--", linewidth=1)
    ax.set_xlabel("t [s]")
    ax.set_title(f"{name} ({kind}): reproduction (solid)"
                 + (" vs demonstration (dashed)" if demo is not None else ""))
    ax.legend(loc="best", fontsize="small", ncol=2)
    ax.grid(True, alpha=0.3)
    if with_speed:
        ax2 = axes[1, 0]
        sdot, _ = speeds_and_arc_length(t, y)
        ax2.plot(t, sdot, label="reproduction")
        if demo is not None and demo.t.size >= 2:
            dsdot, _ = speeds_and_arc_length(demo.t, demo.y)
            ax2.plot(demo.t - demo.t[0], dsdot, linestyle="--", label="demonstration")
        ax2.set_xlabel("t [s]")
        ax2.set_ylabel("speed ||dy/dt||")
        ax2.set_title("speed profile")
        ax2.legend(loc="best", fontsize="small")
        ax2.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
