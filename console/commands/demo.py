"""``cell demo``: a short, teach-like tour of the skills library on the terminal.

An operator "teaches" a reaching motion several times by hand (synthesised here: the same
arched path to different goals on the table, each at its own human-like, uneven speed), the
cell fits an AL-DMP to each demonstration, generalises a new motion to a goal that was never
shown, and converts it to a standard DMP for the controller. Everything is printed as tables.
"""

from __future__ import annotations

import time

import click
import numpy as np
from numpy.typing import NDArray
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from skills import ALDMP, DMP, SkillFamily
from skills.errors import OutOfRegionError

FloatArray = NDArray[np.float64]

#: Where every demonstration starts (robot base frame) [m].
START = np.array([0.35, -0.20, 0.30])
#: Height of the arch over the straight line, so the path clears parts on the table [m].
ARCH = 0.08
#: Sampling rate of the recorded demonstrations [Hz].
RATE = 250.0


def _path(goal: FloatArray, p: FloatArray) -> FloatArray:
    """Arched reaching path from START to ``goal`` at path parameters ``p`` in [0, 1]."""
    line = START + p[:, None] * (goal - START)
    return line + (4.0 * ARCH * p * (1.0 - p))[:, None] * np.array([0.0, 0.0, 1.0])


def _demonstration(goal: FloatArray, rng: np.random.Generator) -> tuple[FloatArray, FloatArray]:
    """One hand-guided demonstration: uneven, human-like timing of the arched path."""
    duration = rng.uniform(1.6, 3.2)
    t = np.arange(0.0, duration + 1e-9, 1.0 / RATE)
    u = t / t[-1]
    mj = 10 * u**3 - 15 * u**4 + 6 * u**5
    skew = rng.uniform(0.6, 1.6)             # hesitant or eager start
    p = mj**skew
    noise = rng.normal(scale=2e-5, size=(t.size, 3))   # 20 µm sensor noise
    return t, _path(goal, p) + noise


def _path_error_mm(prim: ALDMP | DMP, goal: FloatArray) -> float:
    """RMS distance [mm] between the primitive's path and the true arched path to ``goal``."""
    if isinstance(prim, DMP):
        _, y = prim.rollout(0.002)
    else:
        _, y = prim.path(400)
    seg = np.linalg.norm(np.diff(y, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)]) / seg.sum()
    true = _path(goal, np.linspace(0.0, 1.0, 4001))
    tseg = np.linalg.norm(np.diff(true, axis=0), axis=1)
    ts = np.concatenate([[0.0], np.cumsum(tseg)]) / tseg.sum()
    ref = np.stack([np.interp(s, ts, true[:, j]) for j in range(3)], axis=1)
    return float(1e3 * np.sqrt(np.mean(np.sum((y - ref) ** 2, axis=1))))


@click.command()
@click.option("--seed", default=7, show_default=True, help="Seed of the synthetic operator.")
def demo(seed: int) -> None:
    """Teach a reach five times, generalise it to a new goal and print the results.

    Nothing is written to disk; this only shows the skills library at work.
    """
    rng = np.random.default_rng(seed)
    out = Console()
    goals = np.array([[0.55, 0.05, 0.10], [0.55, 0.25, 0.10], [0.70, 0.05, 0.10],
                      [0.70, 0.25, 0.10], [0.62, 0.15, 0.10]])
    demos = [_demonstration(g, rng) for g in goals]

    taught = Table(title="1. Taught by hand: one AL-DMP per demonstration")
    for col in ("demo", "goal x, y [m]", "duration [s]", "samples", "length L [m]",
                "fit [ms]", "path error [mm]"):
        taught.add_column(escape(col), justify="right")
    for i, ((t, y), g) in enumerate(zip(demos, goals, strict=True), start=1):
        t0 = time.perf_counter()
        al = ALDMP.fit(t, y, n_weights=30, n_speed_weights=20)
        fit_ms = 1e3 * (time.perf_counter() - t0)
        taught.add_row(str(i), f"{g[0]:.2f}, {g[1]:.2f}", f"{t[-1]:.2f}", str(t.size),
                       f"{al.length_:.3f}", f"{fit_ms:.1f}", f"{_path_error_mm(al, g):.3f}")
    out.print(taught)

    queries = goals[:, :2]
    fam_al = SkillFamily.fit(demos, queries, kind="aldmp", n_weights=30, n_speed_weights=20)
    fam_dmp = SkillFamily.fit(demos, queries, kind="dmp", n_weights=30)
    new_goal = np.array([0.60, 0.20, 0.10])
    gen = Table(title=f"2. Generalised to a goal never shown: x, y = {new_goal[0]:.2f}, "
                      f"{new_goal[1]:.2f} m")
    for col in ("representation", "length [m]", "duration [s]", "goal error [mm]",
                "path error [mm]"):
        gen.add_column(escape(col), justify="right")
    al_new = fam_al.generalize(new_goal[:2])
    if not isinstance(al_new, ALDMP):     # a family of kind "aldmp" generalises to AL-DMPs
        raise TypeError(f"expected an ALDMP from the AL-DMP family, got {type(al_new).__name__}")
    dmp_new = fam_dmp.generalize(new_goal[:2])
    t_al, y_al = al_new.rollout(0.002)
    t_dmp, y_dmp = dmp_new.rollout(0.002)
    gen.add_row("AL-DMP (path and speed apart)", f"{al_new.length_:.3f}", f"{t_al[-1]:.2f}",
                f"{1e3 * np.linalg.norm(y_al[-1] - new_goal):.2f}",
                f"{_path_error_mm(al_new, new_goal):.3f}")
    gen.add_row("DMP (time-based)", "", f"{t_dmp[-1]:.2f}",
                f"{1e3 * np.linalg.norm(y_dmp[-1] - new_goal):.2f}",
                f"{_path_error_mm(dmp_new, new_goal):.3f}")
    out.print(gen)

    ctrl = al_new.to_dmp(dt=0.002)
    t_c, y_c = ctrl.rollout(0.001)
    out.print(f"3. For the controller the AL-DMP becomes a standard DMP: {ctrl.n_weights} "
              f"weights, {t_c.size} steps at 1 kHz, ends "
              f"{1e3 * np.linalg.norm(y_c[-1] - new_goal):.2f} mm from the goal.")
    try:
        fam_al.generalize([0.95, 0.60])
    except OutOfRegionError as exc:
        out.print("4. A goal outside the taught area is refused, never guessed:")
        out.print(f"   [yellow]{escape(str(exc))}")
