"""``cell run --seed`` reproduces a run in the workspace's simulated cell; without it each run
draws a fresh seed that the journal records; ``--repeat`` derives one seed per run."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from console.cli import cell
from engine.operations.runs import run_seeds

pytest.importorskip("sim.cell")


def _heights(runner: CliRunner, home: str, last: int) -> list[float]:
    rep = json.loads(runner.invoke(cell, ["kpi", "report", "--home", home, "--json",
                                          "--last", str(last)]).stdout)
    return [v for k in rep["kpis"] if k["name"] == "heat_shield_height" for v in k["values"]]


def _seeds(runner: CliRunner, home: str, doc: dict) -> list[int]:
    out = []
    for r in doc.get("runs", [doc]):
        shown = json.loads(runner.invoke(cell, ["runs", "show", r["run"], "--home", home,
                                                "--json"]).stdout)
        entries = shown.get("entries") or shown.get("journal") or []
        out += [e["seed"] for e in entries if e.get("kind") == "run_started"]
    return out


@pytest.mark.slow
def test_seed_reproduces_a_run_and_repeat_journals_each_seed(tmp_path: Path) -> None:
    runner = CliRunner()
    home = str(tmp_path / "ws")
    assert runner.invoke(cell, ["init", "--home", home, "--json"]).exit_code == 0
    values = []
    for _ in range(2):
        res = runner.invoke(cell, ["run", "headlight_x07", "--autonomy", "full", "--seed", "42",
                                   "--home", home, "--json"])
        assert res.exit_code == 0, res.output
        assert _seeds(runner, home, json.loads(res.stdout)) == [42]
        values += _heights(runner, home, 1)
    assert len(values) == 2 and values[0] == values[1]            # bit for bit

    res = runner.invoke(cell, ["run", "headlight_x07", "--autonomy", "full", "--repeat", "2",
                               "--seed", "42", "--home", home, "--json"])
    assert res.exit_code == 0, res.output
    assert _seeds(runner, home, json.loads(res.stdout)) == run_seeds(42, 2)
    repeated = _heights(runner, home, 2)
    assert len(set(repeated)) == 2 and values[0] not in repeated

    fresh = runner.invoke(cell, ["run", "headlight_x07", "--autonomy", "full",
                                 "--home", home, "--json"])
    assert fresh.exit_code == 0, fresh.output
    (seed,) = _seeds(runner, home, json.loads(fresh.stdout))
    assert isinstance(seed, int) and seed not in (42, *run_seeds(42, 2))

    text = runner.invoke(cell, ["kpi", "report", "--home", home, "--hist"])
    assert text.exit_code == 0, text.output
    assert "heat_shield_height [mm]: # measured" in text.output, text.output
    # binary KPIs have no capability to explain: one note for them, in assembly order
    assert "n/a lwr_drive_ok, bulb_holder_ok: binary OK/NOK, success rate only" in text.output


def test_run_seeds_are_reproducible_distinct_and_in_range() -> None:
    assert run_seeds(7, 1) == [7]
    seeds = run_seeds(7, 40)
    assert seeds == run_seeds(7, 40) and len(set(seeds)) == 40
    assert all(0 <= s < 2 ** 63 for s in seeds) and seeds != run_seeds(8, 40)


@pytest.mark.slow
def test_the_same_seed_in_two_fresh_workspaces_gives_the_same_kpi_report(tmp_path: Path
                                                                         ) -> None:
    """A Run@Rate series reproduces bit for bit from its seed alone: two fresh workspaces
    (each ``cell init``), the X07/X82 pair with ``--repeat`` and the same ``--seed``, give the
    same ``cell kpi report --json`` (every measured value, mu, sigma, Cp, Cpk, cycle times)."""
    runner = CliRunner()
    reports = []
    for name in ("a", "b"):
        home = str(tmp_path / name)
        assert runner.invoke(cell, ["init", "--home", home, "--json"]).exit_code == 0
        for behaviour, repeat in (("headlight_x07", "2"), ("headlight_x82", "1")):
            res = runner.invoke(cell, ["run", behaviour, "--autonomy", "full", "--repeat",
                                       repeat, "--seed", "2026", "--home", home, "--json"])
            assert res.exit_code == 0, res.output
        rep = runner.invoke(cell, ["kpi", "report", "--home", home, "--json"])
        assert rep.exit_code == 0, rep.output
        reports.append(json.loads(rep.stdout))
    ids = [r.pop("run_ids") for r in reports]          # each workspace names its own runs
    assert len(ids[0]) == len(ids[1]) == 3 and not set(ids[0]) & set(ids[1])
    assert reports[0] == reports[1]
    kpis = {k["name"]: k for k in reports[0]["kpis"]}
    assert reports[0]["runs"] == 3 and reports[0]["finished"] == 3
    assert kpis["lwr_drive_ok"]["n"] == 3                       # both housings of the pair
    heights = kpis["heat_shield_height"]["values"]
    assert len(heights) == 2 and heights[0] != heights[1]       # one seed per run: spread
