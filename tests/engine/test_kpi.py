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
