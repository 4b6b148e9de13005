"""Honest capability figures (issue 15): Cp and Cpk are n/a with the reason, never a number,
when they cannot be estimated; the acceptance verdict is Cpk >= 1.33 per KPI."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from engine.kpi import (
    CPK_REQUIRED,
    RunAtRate,
    RunSample,
    capability_na,
    kpi_statistics,
    process_capability,
    run_at_rate,
)
from engine.operations.kpi import KpiReport, RunSelection, histogram_lines, kpi_histogram
from engine.operations.kpi import report_lines as _report_lines


def report_lines(rep: RunAtRate) -> list[str]:
    """The report's lines of statistics made without a store."""
    return _report_lines(KpiReport(RunSelection(None, None, (), ()), rep))


def _rec(name: str, value: float, lsl: float | None = 10.5, usl: float | None = 11.5,
         **extra: object) -> dict:
    return {"name": name, "value": value, "lsl": lsl, "usl": usl, "unit": "mm",
            "target": 11.0, "binary": False, **extra}


@pytest.mark.parametrize(("records", "reason"), [
    ([_rec("h", 11.0)], "needs at least 2 values, got 1"),
    ([_rec("h", 11.0), _rec("h", 11.0), _rec("h", 11.0)],
     "sigma = 0: all 3 values are equal"),
    ([_rec("h", 10.9, lsl=None), _rec("h", 11.1, lsl=None)], "no LSL given"),
    ([_rec("h", 10.9, usl=None), _rec("h", 11.1, usl=None)], "no USL given"),
    ([_rec("h", 10.9, None, None), _rec("h", 11.1, None, None)], "no LSL and no USL given"),
    ([{**_rec("h", 1.0), "binary": True, "ok": True}] * 3, "binary OK/NOK KPI"),
])
def test_cp_and_cpk_are_na_with_the_reason(records: list[dict], reason: str) -> None:
    (k,) = kpi_statistics(records)
    assert k.cp is None and k.cpk is None and k.capable is None
    assert k.verdict == "n/a"
    assert k.capability_na.startswith(reason)
    doc = k.to_dict()
    assert doc["cp"] is None and doc["verdict"] == "n/a" and doc["capability_na"] == \
        k.capability_na
    json.dumps(doc)


def test_numbers_come_with_no_reason_and_the_verdict_follows_cpk() -> None:
    good = [_rec("h", v) for v in (10.95, 11.0, 11.05, 10.98, 11.02)]
    poor = [_rec("p", v) for v in (10.6, 11.4, 10.7, 11.3)]
    stats = {k.name: k for k in kpi_statistics(good + poor)}
    assert stats["h"].capability_na == "" and stats["h"].cpk is not None
    assert stats["h"].cpk >= CPK_REQUIRED and stats["h"].verdict == "confirmed"
    assert stats["p"].cpk is not None and stats["p"].cpk < CPK_REQUIRED
    assert stats["p"].verdict == "not confirmed"
    mu, sigma, cp, cpk = process_capability(stats["h"].values, 10.5, 11.5)
    assert (cp, cpk) == (stats["h"].cp, stats["h"].cpk)


def test_capability_na_agrees_with_process_capability() -> None:
    """Whenever process_capability gives no Cpk, capability_na names a reason, and back."""
    cases = [([11.0], 10.5, 11.5), ([11.0, 11.0], 10.5, 11.5), ([10.9, 11.2], None, 11.5),
             ([10.9, 11.2], 10.5, None), ([10.9, 11.2], 10.5, 11.5)]
    for values, lsl, usl in cases:
        _, sigma, _, cpk = process_capability(values, lsl, usl)
        assert (cpk is None) == bool(capability_na(False, len(values), sigma, lsl, usl))


def test_a_station_nok_counts_against_the_success_rate_and_its_reason_is_reported() -> None:
    recs = [_rec("heat_shield_height", 11.0), _rec("heat_shield_height", 11.05),
            _rec("heat_shield_height", 11.2, ok=False,
                 reason="heat_shield: pressed 0.60 mm beyond its seat (the gripper gives "
                        "0.50 mm): damaged")]
    rep = run_at_rate([RunSample(f"r{i}", "headlight_x07", "finished", 100.0, [r])
                       for i, r in enumerate(recs)])
    (k,) = rep.kpis
    assert k.n_ok == 2 and k.success_rate == pytest.approx(200.0 / 3)
    assert k.nok_reasons == (recs[2]["reason"],)
    text = "\n".join(report_lines(rep))
    assert "NOK heat_shield_height: heat_shield: pressed 0.60 mm" in text
    assert "Cpk >= 1.33" in text.splitlines()[3]          # the verdict column's header


def test_the_report_says_why_a_capability_is_na(tmp_path: Path) -> None:
    recs = [_rec("screw_height", 22.3, 21.8, 22.8)] * 3 + [_rec("one", 1.0)]
    rep = run_at_rate([RunSample("r", "b", "finished", 10.0, recs)])
    lines = report_lines(rep)
    assert "n/a one: needs at least 2 values, got 1" in lines
    assert any(line.startswith("n/a screw_height: sigma = 0") for line in lines)
    row = next(line for line in lines if line.startswith("screw_height"))
    assert row.split()[-3:] == ["n/a", "n/a", "n/a"]        # Cp, Cpk, verdict


def test_kpi_report_json_carries_the_verdict(tmp_path: Path) -> None:
    from console.cli import cell

    res = CliRunner().invoke(cell, ["kpi", "report", "--home", str(tmp_path), "--json"])
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["kpis"] == []


def test_the_text_histogram_counts_every_value_and_marks_the_limits() -> None:
    values = [10.9, 10.95, 11.0, 11.0, 11.02, 11.05, 11.1, 11.2]
    (k,) = kpi_statistics([_rec("h", v) for v in values])
    hist = kpi_histogram(k)
    assert hist is not None and int(hist.counts.sum()) == len(values)
    assert hist.edges[0] <= 10.5 and hist.edges[-1] >= 11.5        # LSL and USL inside
    assert hist.expected.sum() == pytest.approx(len(values), rel=0.05)
    rows = histogram_lines(k, width=44, height=6)
    assert rows[0] == "h [mm]: # measured (n 8), * fitted Gaussian"
    assert histogram_lines(k, width=30)[0] == "h [mm]: # n 8, * Gaussian"
    assert len(rows) == 6 + 3 and all(len(r) <= 44 for r in rows)
    axis = rows[-2]
    assert axis.startswith(" 0└") or axis.startswith("0└")
    assert axis.index("L") < axis.index("T") < axis.index("U")
    assert any("*" in r for r in rows[1:-2]) and any("#" in r for r in rows[1:-2])
    ends = rows[-1].split()
    assert float(ends[0]) == pytest.approx(hist.edges[0], abs=1e-3)  # the range's ends
    assert float(ends[-1]) == pytest.approx(hist.edges[-1], abs=1e-3)
    binary = kpi_statistics([{**_rec("b", 1.0), "binary": True, "ok": True}])[0]
    assert histogram_lines(binary) == [] and kpi_histogram(binary) is None
