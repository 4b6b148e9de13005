"""The ``ls``-like commands at 80 columns, as an operator reads them: every name and id whole
(the name is the key), column headers, other columns wrapped; long inputs echoed as excerpts."""

from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner

from console.cli import cell
from engine.store import Skill, SkillStore
from engine.workspace import open_workspace

#: Names that a 16-column name column once cut to the same ``x07_bulb_holder…``.
BULB = ["x07_bulb_holder_pick", "x07_bulb_holder_seat", "x07_bulb_holder_transfer"]
TIMED = """\
parameters:
  secs: {type: number, default: 0.0}
outcomes: [finished, failed]
states:
  settle_the_screwed_part:
    type: wait
    args: {seconds: $param.secs}
    transitions: {done: finished, failed: failed}
"""


def _cli(home: Path, *args: str) -> tuple[int, str, str]:
    result = CliRunner().invoke(cell, [*args, "--home", str(home)], env={"COLUMNS": "80"})
    return result.exit_code, result.stdout, result.stderr


def _rows(out: str) -> list[str]:
    lines = out.splitlines()
    assert lines and max(len(line) for line in lines) <= 80, out
    return lines


@pytest.fixture
def home(tmp_path: Path) -> Path:
    ws = open_workspace(tmp_path / "home")
    store = SkillStore(ws.store_dir)
    for name in [*BULB, "a_skill_with_a_name_well_beyond_thirty_characters"]:
        store.put(Skill(name, "cartesian_pose", {"pose": [0.5, 0.0, 0.4, 1.0, 0.0, 0.0, 0.0]}))
    ws.behaviours_dir.mkdir(parents=True, exist_ok=True)
    (ws.behaviours_dir / "screw_side_timed.yaml").write_text(TIMED)
    return ws.root


def test_skills_ls_shows_every_name_whole_at_80_columns(home: Path) -> None:
    code, out, _ = _cli(home, "skills", "ls")
    assert code == 0
    lines = _rows(out)
    assert "name" in lines[1] and "kind" in lines[1]
    for name in [*BULB, "a_skill_with_a_name_well_beyond_thirty_characters"]:
        assert sum(line.split()[0] == name for line in lines if line.split()) == 1, out
    assert "…" not in out


def test_runs_ls_has_headers_and_whole_ids_and_names(home: Path) -> None:
    code, _, err = _cli(home, "run", "screw_side_timed", "--cell", "fake")
    assert code == 0, err
    code, out, _ = _cli(home, "runs", "ls")
    assert code == 0
    lines = _rows(out)
    header = " ".join(lines[:2])
    for column in ("run", "behaviour", "result", "state", "by", "started"):
        assert column in header, out
    row = next(line for line in lines if line.startswith("R"))
    run_id, behaviour, result = row.split()[:3]
    assert behaviour == "screw_side_timed" and result == "finished"
    code, shown, _ = _cli(home, "runs", "show", run_id)
    assert code == 0 and run_id in shown


def test_jobs_ls_is_a_table_with_whole_ids(home: Path, tmp_path: Path) -> None:
    result = CliRunner().invoke(cell, ["layout", "example", "modular"])
    assert result.exit_code == 0
    problem = result.stdout
    path = tmp_path / "problem_with_a_long_file_name.yaml"
    path.write_text(problem)
    code, job_id, err = _cli(home, "layout", "submit", str(path))
    assert code == 0, err
    code, out, _ = _cli(home, "jobs", "ls")
    lines = _rows(out)
    assert lines[0].split()[:3] == ["id", "kind", "state"], out
    assert any(line.split()[:3] == [job_id.strip(), "layout", "queued"] for line in lines), out


def test_a_long_input_is_quoted_as_an_excerpt(home: Path) -> None:
    long_name = "b" * 500
    code, _, err = _cli(home, "skills", "show", long_name)
    assert code == 3
    assert "(500 characters)" in err and long_name not in err and len(err) < 200, err
    code, _, err = _cli(home, "run", "screw_side_timed", "--cell", "fake",
                        "--param", f"secs={'9' * 300}x")
    assert code == 2
    assert "(301 characters)" in err and "9" * 300 not in err and len(err) < 300, err


def test_table_lines_keep_keys_whole_and_fit_the_width() -> None:
    from console.commands._table import table_lines

    rows = [[name, "cartesian_pose", "1", "2026-12-20 00:11:23 UTC", "operator@cell-pc"]
            for name in [*BULB, "n" * 70]]
    for width in (80, 60):
        lines = table_lines(["name", "kind", "v", "written", "by"], rows, keys=2, width=width)
        assert all(len(line) <= width for line in lines if line != "n" * 70), lines
        for name in [*BULB, "n" * 70]:
            assert sum(line.split()[:1] == [name] for line in lines) == 1, lines
        assert "n" * 70 in lines                        # whole, on a line of its own
        assert "cartesian_pose" in "\n".join(lines)


GAUGE = """\
parameters:
  h: {type: number, default: 11.0}
outcomes: [finished, failed]
states:
  heat_shield:
    type: measure
    args: {kpi: heat_shield_height_above_the_housing_datum, value: $param.h, lsl: 10.5,
           usl: 11.5, target: 11.0, unit: mm}
    transitions: {ok: bulb_holder, nok: failed, failed: failed}
  bulb_holder:
    type: measure
    args: {kpi: bulb_holder_ok, value: true}
    transitions: {ok: finished, nok: failed, failed: failed}
"""


def test_kpi_report_fits_80_columns_with_every_kpi_name_whole(home: Path) -> None:
    from engine.behaviours.executor import Executor, RunOptions
    from engine.behaviours.format import load_tree
    from engine.fake import default_fake_cell

    ws = open_workspace(home)
    (ws.behaviours_dir / "gauge.yaml").write_text(GAUGE)
    tree = load_tree(ws.behaviours_dir / "gauge.yaml", ws.behaviours_dir)
    store = SkillStore(ws.store_dir)
    for h in (10.9, 11.0, 11.15):
        options = RunOptions(autonomy="full", params={"h": h}, tick=0.05)
        assert Executor(tree, cell=default_fake_cell(), store=store,
                        options=options).run().status == "finished"
    code, out, _ = _cli(home, "kpi", "report", "--behaviour", "gauge")
    assert code == 0, out
    lines = _rows(out)
    header = next(line for line in lines if line.startswith("KPI "))
    assert header.split()[-3:] == ["Cpk", ">=", "1.33"] and "success %" in header
    names = ["heat_shield_height_above_the_housing_datum [mm]", "bulb_holder_ok [OK/NOK]"]
    for name in names:
        assert sum(line.split()[:1] == name.split()[:1] for line in lines
                   if not line.startswith("n/a")) == 1, out
    row = lines[lines.index(next(line for line in lines if line.startswith(names[0]))) + 1]
    assert row.split() == ["3", "10.5", "11.5", "11", "100.00", "11.017", "0.126", "1.32",
                           "1.28", "NO"], out        # (0.4833 mm) / (3 x 0.1258 mm)


def test_behaviours_ls_fits_80_columns_with_every_name_whole(home: Path) -> None:
    folder = home / "behaviours"
    long_name = "a_behaviour_with_a_name_well_beyond_thirty_chars"
    (folder / f"{long_name}.yaml").write_text(TIMED.replace("default: 0.0", "default: 0.5"))
    (folder / "not_yaml.yaml").write_text("states: [\n")
    code, out, _ = _cli(home, "behaviours", "ls")
    assert code == 0
    lines = _rows(out)
    header = " ".join(lines[:2])
    for column in ("name", "check", "last", "skills", "description"):
        assert column in header, out
    for name, check in (("screw_side_timed", "ok"), (long_name, "ok"),
                        ("not_yaml", "unreadable")):
        at = [i for i, line in enumerate(lines) if line.split()[:1] == [name]]
        assert len(at) == 1, out                # a name too long for the column: own line
        assert check in (lines[at[0]] + " " + lines[at[0] + 1]).split()[:3], out
    assert "not_yaml: not_yaml.yaml:" in out and "…" not in out
