"""``cell behaviours ls`` over the real command line, on a workspace made by ``cell init``: one
row per behaviour file with its check (the Sequences screen's), the skills it names, its
description and its last run; a file that does not parse is a row saying why; an empty folder
says how to get the examples, and that command works; the listing starts no simulator."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from _tui_helpers import fake_app, run, until
from click.testing import CliRunner
from textual.widgets import DataTable

from console.cli import cell
from console.tui.screens.sequences import SequencesScreen
from engine.behaviours.examples import EXAMPLES
from engine.behaviours.format import load_tree
from engine.store import Skill, SkillStore

ROOT = Path(__file__).resolve().parents[2]

BROKEN = "outcomes: [finished, failed\nstates:\n  a: {type: wait}\n"
UNKNOWN_SKILL = """\
description: Go home with a skill nobody taught.
outcomes: [finished, failed]
states:
  go:
    type: move_joint_pose
    args: {skill: never_taught}
    transitions: {done: finished, failed: failed}
"""
TIMED = """\
description: Wait a moment.
outcomes: [finished, failed]
states:
  settle:
    type: wait
    args: {seconds: 0.0}
    transitions: {done: finished, failed: failed}
"""


def _cli(home: Path, *args: str) -> tuple[int, str, str]:
    r = CliRunner().invoke(cell, [*args, "--home", str(home)], env={"COLUMNS": "80"})
    return r.exit_code, r.stdout, r.stderr


def _listing(home: Path) -> dict[str, dict[str, Any]]:
    code, out, err = _cli(home, "behaviours", "ls", "--json")
    assert code == 0, err
    return {b["name"]: b for b in json.loads(out)["behaviours"]}


@pytest.fixture(scope="module")
def initialised(tmp_path_factory: pytest.TempPathFactory) -> Path:
    home = tmp_path_factory.mktemp("init") / "home"
    code, _, err = _cli(home, "init")
    assert code == 0, err
    return home


@pytest.fixture
def home(initialised: Path, tmp_path: Path) -> Path:
    """A copy of the ``cell init`` workspace with a broken file, a behaviour naming a skill
    that is not in the store, and a quick one to run."""
    copy = tmp_path / "home"
    shutil.copytree(initialised, copy)
    folder = copy / "behaviours"
    (folder / "broken.yaml").write_text(BROKEN)
    (folder / "unknown_skill.yaml").write_text(UNKNOWN_SKILL)
    (folder / "timed.yml").write_text(TIMED)
    return copy


def test_every_file_is_a_row_with_its_check_skills_and_description(home: Path) -> None:
    found = _listing(home)
    assert set(found) == {*EXAMPLES, "broken", "unknown_skill", "timed"}
    for name in EXAMPLES:
        assert found[name]["status"] == "ok" and found[name]["problems"] == [], found[name]
        tree = load_tree(home / "behaviours" / f"{name}.yaml")
        assert found[name]["description"] == tree.description
    # the skills named, literally or through a parameter's default, sub-behaviours included
    assert "home" in found["headlight_x07"]["skills"]
    assert "round_part_screw" in found["screw_side"]["skills"]
    assert "round_part_screw" in found["screw_round_part"]["skills"]
    broken = found["broken"]
    assert broken["status"] == "unreadable" and not broken["ok"]
    assert broken["problems"][0]["file"].endswith("broken.yaml")
    assert "not valid YAML" in broken["problems"][0]["message"]
    unknown = found["unknown_skill"]
    assert unknown["status"] == "invalid" and unknown["skills"] == ["never_taught"]
    assert "no skill named 'never_taught' in the store" in unknown["problems"][0]["message"]
    assert unknown["description"] == "Go home with a skill nobody taught."


def test_the_table_fits_80_columns_and_says_why_a_file_cannot_run(home: Path) -> None:
    code, out, err = _cli(home, "behaviours", "ls")
    assert code == 0, err
    lines = out.splitlines()
    assert max(len(line) for line in lines) <= 80, out
    assert lines[0].split()[:2] == ["name", "check"] and "description" in lines[0], out
    rows = {line.split()[0]: line.split() for line in lines[2:] if line[:1].strip()}
    assert rows["broken"][1] == "unreadable" and rows["unknown_skill"][1] == "invalid"
    assert rows["headlight_x07"][1] == "ok" and rows["timed"][1] == "ok"
    text = " ".join(out.split())
    assert "broken: broken.yaml:2: not valid YAML" in text, out
    assert "unknown_skill: unknown_skill.yaml:6: argument 'skill' of state 'go': no skill " \
        "named 'never_taught' in the store; fix: teach it" in text, out
    assert "Traceback" not in out + err


def test_the_last_run_shows_once_a_run_ended_elsewhere(home: Path) -> None:
    assert _listing(home)["timed"]["last_run"] is None
    code, out, err = _cli(home, "run", "timed", "--cell", "fake", "--json")
    assert code == 0, err
    run = json.loads(out)["run"]
    last = _listing(home)["timed"]["last_run"]
    assert last["run"] == run and last["status"] == "finished"
    assert _listing(home)["reposition_rail"]["last_run"] is None
    code, out, _ = _cli(home, "behaviours", "ls")
    row = next(line.split() for line in out.splitlines() if line.startswith("timed "))
    assert row[:3] == ["timed", "ok", "finished"], out


def test_an_empty_folder_says_how_to_get_the_examples_and_that_command_works(
        tmp_path: Path) -> None:
    home = tmp_path / "home"
    (home / "behaviours").mkdir(parents=True)
    code, out, _ = _cli(home, "behaviours", "ls")
    assert code == 0
    assert out.startswith(f"no behaviours in {home / 'behaviours'}"), out
    suggested = out.split("`")[1]
    assert suggested == f"cell init --home {home}"
    done = CliRunner().invoke(cell, suggested.split()[1:])
    assert done.exit_code == 0, done.stderr
    assert set(_listing(home)) == set(EXAMPLES)


def test_a_missing_home_is_not_found_and_not_created(tmp_path: Path) -> None:
    home = tmp_path / "typo"
    code, _, err = _cli(home, "behaviours", "ls")
    assert code == 3 and "does not exist" in err and f"cell init --home {home}" in err
    assert not home.exists()


def test_ls_starts_no_simulator_nor_ui(home: Path) -> None:
    probe = ("import sys\nfrom console.cli import main\n"
             "sys.argv = ['cell', 'behaviours', 'ls', '--json']\n"
             "try:\n    main()\nexcept SystemExit as exc:\n    code = exc.code\n"
             "print('@@', code, sorted(m for m in ('pybullet', 'pinocchio', 'textual')"
             " if m in sys.modules))\n")
    proc = subprocess.run([sys.executable, "-c", probe], cwd=ROOT, capture_output=True,
                          text=True, timeout=120, check=False,
                          env={**os.environ, "CELL_HOME": str(home)})
    tail = proc.stdout.rsplit("@@", 1)[-1].split()
    assert tail[:2] == ["0", "[]"], proc.stdout[-500:] + proc.stderr[-2000:]
    assert len(json.loads(proc.stdout.split("\n")[0])["behaviours"]) == len(EXAMPLES) + 3


def test_the_sequences_screen_shows_the_same_checks_and_follows_a_skill_taught_elsewhere(
        tmp_path: Path) -> None:
    """One listing for both front ends: the Behaviours box marks what ``cell behaviours ls``
    calls ok and not; a skill taught from the command line makes the screen's row turn ok."""
    app = fake_app(tmp_path, cell_factory=None, extras={"run_cell": "fake"})
    home = app.ctx.workspace.root
    folder = app.ctx.workspace.behaviours_dir
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "broken.yaml").write_text(BROKEN)
    (folder / "unknown_skill.yaml").write_text(UNKNOWN_SKILL)
    (folder / "timed.yml").write_text(TIMED)
    listed = _listing(home)
    assert {n: b["ok"] for n, b in listed.items()} == {
        "broken": False, "unknown_skill": False, "timed": True}

    async def go() -> None:
        async with app.run_test(size=(100, 30)) as pilot:
            await until(pilot, lambda: app.control_known, what="control")
            await pilot.press("f3")
            await until(pilot, lambda: isinstance(app.screen, SequencesScreen)
                        and len(app.screen.trees) == 3, timeout=20.0, what="the behaviours")
            table = app.screen.query_one("#behaviours", DataTable)
            checks = {str(table.get_row(n)[0]): str(table.get_row(n)[1]).strip() for n in listed}
            assert checks == {"broken": "✗ 1", "unknown_skill": "✗ 1", "timed": "✓ ok"}
            # taught by another client of the workspace's store
            SkillStore(app.ctx.workspace.store_dir).put(
                Skill("never_taught", "joint_pose", {"q": [0.0] * 7}))
            await until(pilot, lambda: str(table.get_row("unknown_skill")[1]).strip() == "✓ ok",
                        timeout=10.0, what="the row to turn ok")

    run(go())
    assert _listing(home)["unknown_skill"]["ok"]
