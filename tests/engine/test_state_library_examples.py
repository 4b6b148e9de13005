"""The example workspace: install, validate, run to ``finished`` on the fake cell, KPIs."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from engine.behaviours.examples import (
    EXAMPLES,
    example_text,
    install_examples,
)
from engine.behaviours.executor import Executor, RunOptions
from engine.behaviours.format import load_tree
from engine.behaviours.validate import check
from engine.fake import FakeCell, default_fake_cell
from engine.kpi import run_at_rate, run_samples
from engine.store import SkillStore


@pytest.fixture(scope="module")
def workspace(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, SkillStore, FakeCell]:
    root = tmp_path_factory.mktemp("ws")
    cell = default_fake_cell()
    store = SkillStore(root / "store")
    out = install_examples(root, store, cell)
    assert len(out["behaviours"]) == len(EXAMPLES)
    return root, store, cell


def _run(root: Path, store: SkillStore, cell: FakeCell, name: str) -> tuple[str, str, float]:
    tree = load_tree(root / "behaviours" / f"{name}.yaml", root / "behaviours")
    t0 = cell.clock.now()
    options = RunOptions(autonomy="full", tick=0.05)
    res = Executor(tree, cell=cell, store=store, options=options).run()
    return res.status, res.outcome, cell.clock.now() - t0


def test_examples_are_package_data() -> None:
    for name in EXAMPLES:
        assert f"behaviour: {name}" in example_text(name)
    with pytest.raises(KeyError, match="examples"):
        example_text("nope")


def test_teaching_records_provenance_and_demonstrations(workspace: tuple) -> None:
    _, store, cell = workspace
    info = store.get("x07_heat_shield_transfer")
    assert info.kind == "aldmp" and info.provenance is not None
    assert info.provenance.source == "teach"
    demo = store.demonstration("x07_heat_shield_transfer")
    assert demo is not None and len(demo["columns"]) == 7 and len(demo["t"]) > 50
    t, y = np.asarray(demo["t"]), np.asarray(demo["y"])
    assert t[0] == 0.0 and np.all(np.diff(t) > 0) and y.shape == (t.size, 7)
    # teaching ends where it started: at the taught home configuration
    np.testing.assert_allclose(cell.arm.state().q, store.get("home").payload["q"], atol=1e-6)


def test_every_example_validates(workspace: tuple) -> None:
    root, store, cell = workspace
    from engine.behaviours.journal import StoreSkills

    for name in EXAMPLES:
        tree = load_tree(root / "behaviours" / f"{name}.yaml", root / "behaviours")
        assert check(tree, skills=StoreSkills(store), cell=cell) == [], name


def test_examples_run_to_finished_and_switch_by_reconfiguration(workspace: tuple) -> None:
    root, store, cell = workspace
    start = {n: np.asarray(h.state().top_pose) for n, h in cell.hexapods.items()}
    times = {}
    for name in ("headlight_x07", "headlight_x82"):
        status, outcome, times[name] = _run(root, store, cell, name)
        assert (status, outcome) == ("finished", "finished"), name
    moved = {n: float(np.linalg.norm(np.asarray(h.state().top_pose)[:3] - start[n][:3]))
             for n, h in cell.hexapods.items()}
    assert all(d > 1e-3 for d in moved.values())          # X82 layout
    status, outcome, back = _run(root, store, cell, "headlight_x07")
    assert (status, outcome) == ("finished", "finished")
    for n, h in cell.hexapods.items():                      # back in the X07 layout
        np.testing.assert_allclose(np.asarray(h.state().top_pose)[:3], start[n][:3], atol=1e-3)
    assert back > times["headlight_x07"]                   # the reconfiguration took time
    for name in ("reposition_rail", "screw_round_part"):
        rail0 = cell.rail.state().position
        status, outcome, _ = _run(root, store, cell, name)
        assert (status, outcome) == ("finished", "finished"), name
        assert cell.rail.state().position == pytest.approx(rail0, abs=2e-3)
    assert cell.table.state().index == 1 and cell.table.state().plungers_engaged
    assert cell.tool_changer.state().attached == ""

    samples = run_samples(store.db)
    assert all(r.duration is not None and r.duration > 10.0 for r in samples)
    rep = run_at_rate(samples)
    assert rep.runs == 5 and rep.finished == 5
    kpis = {k.name: k for k in rep.kpis}
    assert kpis["heat_shield_height"].n == 2
    assert kpis["heat_shield_height"].mean == pytest.approx(11.0, abs=1e-3)
    assert kpis["screw_height"].mean == pytest.approx(22.3, abs=1e-3)
    assert kpis["lwr_drive_ok"].n == 3 and kpis["lwr_drive_ok"].success_rate == 100.0
    assert kpis["round_part_torque"].n == 3

    from console.cli import cell as cell_cli

    result = CliRunner().invoke(cell_cli, ["kpi", "report", "--home", str(root), "--json",
                                           "--plot", str(root / "kpi.png")])
    assert result.exit_code == 0, result.output
    doc = json.loads(result.output)
    assert doc["runs"] == 5 and doc["plot"]["panels"] == 3
    assert (root / "kpi.png").stat().st_size > 1000
    text = CliRunner().invoke(cell_cli, ["kpi", "report", "--home", str(root),
                                         "--behaviour", "headlight_x07"])
    assert text.exit_code == 0 and "heat_shield_height" in text.output
    assert "runs: 2 (headlight_x07)" in text.output


def test_a_fault_fails_the_run_safely(workspace: tuple, tmp_path: Path) -> None:
    cell = default_fake_cell()
    store = SkillStore(tmp_path / "store")
    install_examples(tmp_path, store, cell)
    cell.inject_fault("lock_fails")
    status, outcome, _ = _run(tmp_path, store, cell, "headlight_x82")
    assert (status, outcome) == ("finished", "failed")       # the behaviour's failed outcome
    assert not cell.arm.state().moving
    assert all(h.state().brakes_engaged for h in cell.hexapods.values())
    runs = run_samples(store.db)
    assert [r.status for r in runs] == ["failed"]             # not a successful cycle


def test_second_install_keeps_edits_and_retaught_skills(tmp_path: Path) -> None:
    cell = default_fake_cell()
    store = SkillStore(tmp_path / "store")
    install_examples(tmp_path, store, cell, teach=False)
    path = tmp_path / "behaviours" / "reposition_rail.yaml"
    path.write_text(path.read_text() + "# edited\n")
    out = install_examples(tmp_path, store, cell)
    assert out["behaviours"] == [] and "home" in out["skills"]
    assert path.read_text().endswith("# edited\n")
    again = install_examples(tmp_path, store, cell)
    assert again == {"behaviours": [], "skills": []}
    assert not list((tmp_path / "behaviours").glob("*.json"))     # no stored hexapod paths


def test_headlight_x07_runs_to_finished_in_the_simulation(tmp_path: Path) -> None:
    sim_cell = pytest.importorskip("sim.cell")
    cell = sim_cell.make_sim_cell(None, 0)
    store = SkillStore(tmp_path / "store")
    install_examples(tmp_path, store, cell)
    status, outcome, cycle = _run(tmp_path, store, cell, "headlight_x07")
    assert (status, outcome) == ("finished", "finished")
    assert 60.0 < cycle < 600.0
    kpis = {k.name: k for k in run_at_rate(run_samples(store.db)).kpis}
    assert kpis["heat_shield_height"].n_ok == 1 and kpis["screw_height"].n_ok == 1


def test_reteaching_a_skill_changes_the_next_run_not_the_file(tmp_path: Path) -> None:
    from engine.store import Skill

    cell = default_fake_cell()
    store = SkillStore(tmp_path / "store")
    install_examples(tmp_path, store, cell)
    path = tmp_path / "behaviours" / "headlight_x07.yaml"
    text = path.read_text()
    assert _run(tmp_path, store, cell, "headlight_x07")[:2] == ("finished", "finished")
    seat = store.get("x07_heat_shield_seat")
    pose = list(seat.payload["pose"])
    pose[2] += 0.0002                                   # 0.2 mm higher
    store.put(Skill("x07_heat_shield_seat", "cartesian_pose", {"pose": pose}),
              expected_version=seat.version)
    assert _run(tmp_path, store, cell, "headlight_x07")[:2] == ("finished", "finished")
    assert path.read_text() == text
    values = [k["value"] for r in run_samples(store.db) for k in r.kpis
              if k["name"] == "heat_shield_height"]
    assert values == [pytest.approx(11.0, abs=1e-6), pytest.approx(11.2, abs=1e-6)]
    from engine.behaviours.journal import read_journal

    last = run_samples(store.db)[-1].run_id
    used = [e for e in read_journal(store.db, last)
            if e["kind"] == "skill_used" and e["name"] == "x07_heat_shield_seat"]
    assert used and all(e["version"] == seat.version + 1 for e in used)


def test_taught_rail_example_runs_by_name_and_follows_a_reteach(tmp_path: Path) -> None:
    """``rail_taught_stations`` uses the rail programs taught by guidance in ``cell init``;
    re-teaching ``rail_to_station_b`` moves station B in the next run, the file unchanged."""
    from engine.behaviours.examples.teach_programs import STATION_OFFSET, teach_rail_program
    from engine.behaviours.journal import read_journal

    cell = default_fake_cell()
    store = SkillStore(tmp_path / "store")
    install_examples(tmp_path, store, cell)
    for name in ("rail_to_station_b", "rail_to_station_a"):
        skill = store.get(name)
        assert skill.kind == "reconfiguration" and skill.provenance is not None
        assert skill.provenance.source == "teach"
    rail0 = cell.rail.state().position
    path = tmp_path / "behaviours" / "rail_taught_stations.yaml"
    text = path.read_text()

    def station_b(run_id: str) -> float:
        reports = [e["report"] for e in read_journal(store.db, run_id) if e["kind"] == "program"]
        checks = {c["name"]: c for c in reports[0]["checks"]}
        assert reports[0]["program"].startswith("program rail_to_station_b v")
        return float(checks["rail position error"]["value"])

    tree = load_tree(path, tmp_path / "behaviours")
    res = Executor(tree, cell=cell, store=store, options=RunOptions(autonomy="full",
                                                                    tick=0.05)).run()
    assert (res.status, res.outcome) == ("finished", "finished")
    assert station_b(res.run) <= 1e-3
    assert cell.rail.state().position == pytest.approx(rail0, abs=1e-3)
    teach_rail_program(store, cell, "rail_to_station_b", STATION_OFFSET / 2, "closer station")
    assert store.get("rail_to_station_b").version == 2
    target = store.get("rail_to_station_b").payload["final"]["value"][0]
    assert target == pytest.approx(rail0 + STATION_OFFSET / 2, abs=2e-3)
    res = Executor(load_tree(path, tmp_path / "behaviours"), cell=cell, store=store,
                   options=RunOptions(autonomy="full", tick=0.05)).run()
    assert (res.status, res.outcome) == ("finished", "finished")
    assert path.read_text() == text
    used = [e for e in read_journal(store.db, res.run)
            if e["kind"] == "skill_used" and e["name"] == "rail_to_station_b"]
    assert used and used[0]["version"] == 2
