"""Issue 6: every example sequence runs to ``finished`` in the simulated cell, through the same
commands an operator types (`cell init`, then `cell run NAME --autonomy full`), switching
between the headlights X07 and X82 by hexapod reconfiguration only."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from console.cli import cell

pytest.importorskip("sim.cell")

SEQUENCE = ("headlight_x07", "headlight_x82", "headlight_x07", "reposition_rail",
            "screw_round_part", "screw_side")


def test_every_example_runs_to_finished_in_the_simulated_cell(tmp_path: Path) -> None:
    runner = CliRunner()
    home = str(tmp_path / "ws")
    init = runner.invoke(cell, ["init", "--home", home, "--json"])
    assert init.exit_code == 0, init.output
    hexapods = json.loads(init.stdout)["status"]["hexapods"]
    for name in SEQUENCE:
        res = runner.invoke(cell, ["run", name, "--autonomy", "full", "--home", home, "--json"])
        assert res.exit_code == 0, f"{name}: {res.output}"
        doc = json.loads(res.stdout)
        runs = doc.get("runs", [doc])
        assert all((r["status"], r["outcome"]) == ("finished", "finished") for r in runs), doc
        status = json.loads(runner.invoke(cell, ["sim", "status", "--home", home,
                                                 "--json"]).stdout)["status"]
        assert all(h["brakes_engaged"] for h in status["hexapods"].values()), name
        assert status["rail"]["brakes_engaged"] and status["table"]["plungers_engaged"], name
        assert status["tool_changer"]["attached"] == "", name
        if name == "headlight_x82":
            moved = [n for n, h in status["hexapods"].items()
                     if max(abs(a - b) for a, b in zip(h["top_pose"][:3],
                                                      hexapods[n]["top_pose"][:3],
                                                      strict=True)) > 1e-3]
            assert moved, "X82 must be reached by reconfiguring the hexapods"
