"""Run@Rate statistics (engine.kpi) against hand-computed values and Table 4.4."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st

from engine.errors import BadInput
from engine.kpi import (
    RunSample,
    assembly_order,
    gaussian_density,
    kpi_statistics,
    process_capability,
    run_at_rate,
)


def _rec(name: str, value: float, lsl: float | None = 10.5, usl: float | None = 11.5,
         binary: bool = False) -> dict:
    return {"name": name, "value": value, "lsl": lsl, "usl": usl, "unit": "mm",
            "target": None, "binary": binary, "ok": bool(value) if binary else None}


def test_capability_by_hand_centred() -> None:
    # mean 11.0; squared deviations .01 + 0 + .01 + .04 + .04 = .10; s^2 = .10 / 4
    mu, sigma, cp, cpk = process_capability([10.9, 11.0, 11.1, 10.8, 11.2], 10.5, 11.5)
    s = math.sqrt(0.025)
    assert mu == pytest.approx(11.0)
    assert sigma == pytest.approx(s)
    assert cp == pytest.approx(1.0 / (6 * s))          # (4.1)
    assert cpk == pytest.approx(0.5 / (3 * s))         # (4.2), centred: Cpk = Cp
    assert cp == pytest.approx(1.0540925533894598)


def test_capability_by_hand_off_centre() -> None:
    mu, sigma, cp, cpk = process_capability([11.2, 11.3, 11.4], 10.5, 11.5)
    assert (mu, sigma) == (pytest.approx(11.3), pytest.approx(0.1))
    assert cp == pytest.approx(1.0 / 0.6)
    assert cpk == pytest.approx(0.2 / 0.3)             # nearer the USL


def test_table_4_4_heat_shield() -> None:
    """A sample with the heat shield's mean 10.97 mm and sigma 0.1118 mm (Table 4.4 rounds it to
    0.11) gives the thesis's Cp = 1.49 and Cpk = 1.40 against LSL 10.50, USL 11.50."""
    z = np.random.default_rng(7).normal(size=40)
    z = (z - z.mean()) / z.std(ddof=1)
    values = 10.97 + 0.1118 * z
    _, _, cp, cpk = process_capability(values, 10.50, 11.50)
    assert round(cp, 2) == 1.49 and round(cpk, 2) == 1.40


def test_capability_undefined_cases() -> None:
    assert process_capability([11.0, 11.0], 10.5, 11.5)[2:] == (None, None)     # sigma = 0
    assert process_capability([11.0], 10.5, 11.5) == (11.0, 0.0, None, None)
    assert process_capability([1.0, 2.0], None, 3.0)[2:] == (None, None)
    with pytest.raises(BadInput, match="at least one"):
        process_capability([], 0.0, 1.0)
    with pytest.raises(BadInput, match="finite"):
        process_capability([1.0, math.nan], 0.0, 1.0)
    with pytest.raises(BadInput, match="LSL <= USL"):
        process_capability([1.0, 2.0], 3.0, 1.0)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-100, 100), min_size=2, max_size=30),
       st.floats(-200, 0), st.floats(0.1, 200))
def test_cpk_never_exceeds_cp(values: list[float], lsl: float, width: float) -> None:
    _, sigma, cp, cpk = process_capability(values, lsl, lsl + width)
    if sigma > 1e-9 and cp is not None and cpk is not None:
        assert cpk <= cp + 1e-9


def test_kpi_statistics_groups_and_success_rate() -> None:
    recs = [_rec("heat_shield", v) for v in (10.9, 11.0, 11.1, 10.8, 11.2, 11.6)]
    recs += [_rec("lwr_drive", 1.0, None, None, True), _rec("lwr_drive", 0.0, None, None, True),
             {"name": "junk"}]
    stats = {s.name: s for s in kpi_statistics(recs)}
    assert sorted(stats) == ["heat_shield", "lwr_drive"]
    hs = stats["heat_shield"]
    assert (hs.n, hs.n_ok) == (6, 5)
    assert hs.success_rate == pytest.approx(100 * 5 / 6)
    assert hs.mean == pytest.approx(np.mean([10.9, 11.0, 11.1, 10.8, 11.2, 11.6]))
    assert hs.std == pytest.approx(np.std([10.9, 11.0, 11.1, 10.8, 11.2, 11.6], ddof=1))
    assert hs.capable is False
    lwr = stats["lwr_drive"]
    assert lwr.binary and lwr.success_rate == 50.0 and lwr.cp is None and lwr.capable is None
    json.dumps([s.to_dict() for s in stats.values()])


def test_run_at_rate_summary() -> None:
    runs = [RunSample("r1", "headlight_x07", "finished", 120.0, [_rec("h", 11.0)]),
            RunSample("r2", "headlight_x07", "finished", 130.0, [_rec("h", 11.2)]),
            RunSample("r3", "headlight_x07", "failed", 40.0, [])]
    rep = run_at_rate(runs)
    assert (rep.runs, rep.finished) == (3, 2)
    assert rep.run_success_rate == pytest.approx(200 / 3)
    assert rep.cycle_mean == pytest.approx(125.0)      # failed runs are not cycles
    assert rep.cycle_std == pytest.approx(math.sqrt(50.0))
    assert (rep.cycle_min, rep.cycle_max) == (120.0, 130.0)
    assert rep.kpis[0].n == 2
    d = rep.to_dict()
    json.dumps(d)
    assert d["behaviours"] == ["headlight_x07"]
    empty = run_at_rate([])
    assert empty.run_success_rate is None and empty.cycle_mean is None and empty.kpis == []


def test_gaussian_density_integrates_to_one() -> None:
    x = np.linspace(5.0, 17.0, 20001)
    assert np.trapezoid(gaussian_density(x, 11.0, 0.5), x) == pytest.approx(1.0, abs=1e-6)


def test_kpi_report_command_without_runs(tmp_path: Path) -> None:
    from console.cli import cell as cell_cli

    out = CliRunner().invoke(cell_cli, ["kpi", "report", "--home", str(tmp_path)])
    assert out.exit_code == 0 and "no KPIs recorded" in out.output
    doc = CliRunner().invoke(cell_cli, ["kpi", "report", "--home", str(tmp_path), "--json"])
    assert json.loads(doc.output)["runs"] == 0
    bad = CliRunner().invoke(cell_cli, ["kpi", "report", "--home", str(tmp_path), "--plot",
                                        str(tmp_path / "k.png")])
    assert bad.exit_code == 2 and "nothing to plot" in bad.output


GAUGE = """\
parameters:
  h: {type: number, default: 11.0}
outcomes: [finished, failed]
states:
  heat_shield:
    type: measure
    args: {kpi: heat_shield_height, value: $param.h, lsl: 10.5, usl: 11.5, target: 11.0,
           unit: mm}
    transitions: {ok: finished, nok: failed, failed: failed}
"""


def _table_4_4_heat_shield(n: int = 40) -> list[float]:
    """n values with Table 4.4's heat-shield mean 10.97 mm and sigma 0.1118 mm exactly."""
    z = np.random.default_rng(7).normal(size=n)
    return list(10.97 + 0.1118 * (z - z.mean()) / z.std(ddof=1))


def test_fig_4_3_has_the_histogram_gaussian_limits_and_figures_in_the_legend() -> None:
    from console.commands.kpi import kpi_figure
    from engine.kpi import histogram_edges

    values = _table_4_4_heat_shield()
    (k,) = kpi_statistics([{**_rec("heat_shield_height", v), "target": 11.0}
                           for v in values])
    fig = kpi_figure([k])
    (ax,) = fig.axes
    box = ax.get_legend()
    assert box is not None
    legend = [t.get_text() for t in box.get_texts()]
    figures = legend[-1]
    assert "\u03bc = 10.970 mm" in figures and "\u03c3 = 0.112 mm" in figures
    assert "Cp = 1.49" in figures and "Cpk = 1.40 (confirmed)" in figures
    assert {"fitted Gaussian", "LSL 10.5", "USL 11.5", "target 11"} <= set(legend)
    edges = histogram_edges(values, 10.5, 11.5)
    assert len(ax.patches) == len(edges) - 1                      # the shared bin rule
    assert 7 <= len(edges) - 1 <= 20                              # not n / 2 = 20 thin bars
    assert ax.get_xlabel() == "heat_shield_height [mm]"
    assert ax.get_ylabel() == "probability density [1/mm]"
    (curve,) = [line for line in ax.get_lines() if line.get_label() == "fitted Gaussian"]
    peak = np.asarray(curve.get_ydata(), dtype=float).max()
    assert peak == pytest.approx(1 / (0.1118 * math.sqrt(2 * math.pi)), rel=1e-3)
    import matplotlib.pyplot as plt

    plt.close(fig)


def test_histogram_edges_follow_numpys_auto_rule_and_reach_the_limits() -> None:
    from engine.kpi import MAX_BINS, histogram_edges

    values = _table_4_4_heat_shield()
    auto = len(np.histogram_bin_edges(values, bins="auto")) - 1
    edges = histogram_edges(values, 10.5, 11.5)
    width = np.diff(edges)
    assert width == pytest.approx(np.full(len(width), (max(values) - min(values)) / auto))
    assert edges[0] <= 10.5 and edges[-1] >= 11.5
    assert np.histogram(values, edges)[0].sum() == 40
    far = histogram_edges(values, 0.0, 100.0)                    # limits far out: bounded
    assert len(far) - 1 == MAX_BINS
    one = histogram_edges([11.0, 11.0], 10.5, 11.5)              # sigma = 0: one bin
    assert one[0] <= 10.5 and one[-1] >= 11.5 and np.histogram([11.0, 11.0], one)[0].sum() == 2
    with pytest.raises(BadInput, match="at least one finite"):
        histogram_edges([], 0.0, 1.0)


def test_kpi_report_plot_writes_fig_4_3_from_real_runs(tmp_path: Path) -> None:
    """Runs of a measuring behaviour through the executor on the fake cell, then
    ``cell kpi report --behaviour gauge --last 5 --plot``: the PNG is written from the
    last 5 runs and the JSON says so."""
    from console.cli import cell as cell_cli
    from engine.behaviours.executor import Executor, RunOptions
    from engine.behaviours.format import load_tree
    from engine.fake import default_fake_cell
    from engine.store import SkillStore
    from engine.workspace import open_workspace

    ws = open_workspace(tmp_path / "ws")
    ws.behaviours_dir.mkdir(parents=True, exist_ok=True)
    (ws.behaviours_dir / "gauge.yaml").write_text(GAUGE)
    tree = load_tree(ws.behaviours_dir / "gauge.yaml", ws.behaviours_dir)
    store = SkillStore(ws.store_dir)
    values = _table_4_4_heat_shield(7)
    for h in values:
        res = Executor(tree, cell=default_fake_cell(), store=store,
                       options=RunOptions(autonomy="full", params={"h": h}, tick=0.05)).run()
        assert res.status == "finished"
    png = tmp_path / "fig_4_3.png"
    out = CliRunner().invoke(cell_cli, ["kpi", "report", "--home", str(ws.root), "--behaviour",
                                        "gauge", "--last", "5", "--plot", str(png), "--json"])
    assert out.exit_code == 0, out.output
    doc = json.loads(out.stdout)
    assert doc["plot"] == {"file": str(png), "panels": 1}
    assert doc["runs"] == 5 and doc["kpis"][0]["values"] == pytest.approx(values[-5:])
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    text = CliRunner().invoke(cell_cli, ["kpi", "report", "--home", str(ws.root), "--hist"])
    assert text.exit_code == 0, text.output
    assert "heat_shield_height [mm]: # measured (n 7), * fitted Gaussian" in text.output


def _kpi_run(*names: str) -> list[dict[str, object]]:
    return [{"name": n, "value": 1.0} for n in names]


def test_kpis_come_in_assembly_order_whatever_runs_skip_or_end_early() -> None:
    full = _kpi_run("lwr_drive_ok", "heat_shield_height", "bulb_holder_ok", "screw_height")
    nok = _kpi_run("lwr_drive_ok", "heat_shield_height")            # ended in its NOK branch
    skipped = _kpi_run("lwr_drive_ok", "screw_height")               # a state not reached
    order = ["lwr_drive_ok", "heat_shield_height", "bulb_holder_ok", "screw_height"]
    for runs in ([full], [nok, skipped, full], [skipped, full, nok], [full, full]):
        assert assembly_order(runs) == order
        stats = kpi_statistics((k for r in runs for k in r), assembly_order(runs))
        assert [k.name for k in stats] == order
    assert assembly_order([_kpi_run("b", "a"), _kpi_run("a", "b")]) == ["a", "b"]  # no order
    assert [k.name for k in kpi_statistics(full)] == sorted(order)     # none given: by name
