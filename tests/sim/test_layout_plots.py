"""The layout and path pictures are written as non-empty PNG files."""

from __future__ import annotations

from pathlib import Path

from sim.layout.examples_headlights import headlights_problem
from sim.layout.optimise import optimise
from sim.layout.paths import plan_reconfiguration
from sim.layout.plots import plot_layout, plot_leg_lengths, plot_plan
from sim.layout.problem import problem_from_dict

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _is_png(path: Path, min_bytes: int = 20_000) -> bool:
    data = path.read_bytes()
    return data[:8] == PNG_MAGIC and len(data) > min_bytes


def test_layout_and_leg_length_plots_are_written(tmp_path: Path) -> None:
    problem = problem_from_dict(headlights_problem(collisions=False))
    solution = optimise(problem)
    out = plot_layout(problem, solution, tmp_path / "layout.png")
    assert out == tmp_path / "layout.png" and _is_png(out)
    plan = plan_reconfiguration(problem, solution, "X07", "X82")
    assert _is_png(plot_leg_lengths(plan, tmp_path / "legs.png"))
    assert _is_png(plot_plan(problem, solution, plan, tmp_path / "plan.png"))
    assert _is_png(plot_leg_lengths(plan, tmp_path / "one.png", hexapods=[1]), 10_000)


def test_layout_plot_without_collision_shapes(tmp_path: Path) -> None:
    d = headlights_problem(collisions=False)
    for w in d["workpieces"]:
        del w["mesh"]
    problem = problem_from_dict(d)
    solution = optimise(problem)
    assert _is_png(plot_layout(problem, solution, tmp_path / "bare.png"))


def test_a_layout_plot_takes_the_shape_it_is_given(tmp_path: Path) -> None:
    """Issue 13: a wide box gets the views side by side, a tall one stacked, at that aspect."""
    import matplotlib.image as mpimg

    problem = problem_from_dict(headlights_problem(collisions=False))
    solution = optimise(problem)
    for size, n_rows in (((16.0, 4.0), 1), ((8.4, 8.2), 2), ((3.0, 12.0), 4)):
        out = plot_layout(problem, solution, tmp_path / f"{n_rows}.png", figsize=size)
        h, w = mpimg.imread(out).shape[:2]
        assert abs(w / h - size[0] / size[1]) < 0.02, (size, w, h)
