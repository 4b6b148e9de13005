"""``--home`` / ``$CELL_HOME`` naming a folder that does not exist (issue 16, item 6).

Seen: ``cell skills ls --home /nonexistent`` printed "0 skills", exit 0, and left an empty
workspace at /nonexistent. A command that needs an existing workspace now exits 3 with one line
saying how to create one (and creates nothing); a command that puts something into a workspace
creates it, as on first use; the default workspace is created on first use.
"""

from __future__ import annotations

import json
from pathlib import Path

import click
import pytest
from click.testing import CliRunner
from test_suggested_commands import problem_of

from console.cli import cell
from console.commands._workspace_use import WORKSPACE_USE

#: Arguments that get a command past click's parser (the workspace is opened before they are
#: used); every required argument is ``x`` (or ``1`` for a number).
EXTRA_ARGS: dict[str, list[str]] = {
    "skills export": ["--out", "export.json"],
    "skills generalize": ["--query"],
    "skills plot": ["--out", "plot.png"],
}


def _command(path: str) -> click.Command:
    ctx = click.Context(cell, info_name="cell")
    cmd: click.Command = cell
    for name in path.split():
        assert isinstance(cmd, click.Group)
        sub = cmd.get_command(ctx, name)
        assert sub is not None, path
        cmd = sub
        ctx = click.Context(cmd, info_name=name, parent=ctx)
    return cmd


def _commands_with_home(group: click.Group = cell, prefix: str = "") -> list[str]:
    ctx = click.Context(group, info_name="cell")
    found: list[str] = []
    for name in group.list_commands(ctx):
        sub = group.get_command(ctx, name)
        path = f"{prefix}{name}"
        if isinstance(sub, click.Group):
            found += _commands_with_home(sub, path + " ")
        elif sub is not None and any(p.name == "home" for p in sub.params):
            found.append(path)
    return found


def _args(path: str) -> list[str]:
    out = [*path.split()]
    for p in _command(path).params:
        if isinstance(p, click.Argument) and p.required:
            number = isinstance(p.type, click.types.IntParamType | click.types.FloatParamType)
            out.append("1" if number else "x")
    return out + EXTRA_ARGS.get(path, [])


def test_every_command_with_home_says_whether_it_may_create_the_workspace() -> None:
    assert sorted(_commands_with_home()) == sorted(WORKSPACE_USE)


NEED_EXISTING = sorted(p for p, use in WORKSPACE_USE.items() if use == "existing")


@pytest.mark.parametrize("path", NEED_EXISTING)
def test_a_command_that_needs_the_workspace_refuses_a_missing_home(path: str,
                                                                   tmp_path: Path) -> None:
    home = tmp_path / "no" / "such"
    r = CliRunner().invoke(cell, [*_args(path), "--home", str(home)], input="n\n")
    assert r.exit_code == 3, (r.stdout, r.stderr, r.exception)
    assert r.stderr.count("\n") == 1 and r.stderr.startswith("error: ")
    assert f"cell workspace {home} (--home) does not exist; create it with " \
           f"`cell init --home {home}`" in r.stderr
    assert not home.exists() and not (tmp_path / "no").exists()


def test_a_missing_cell_home_is_refused_too_and_json_says_not_found(tmp_path: Path) -> None:
    home = tmp_path / "typo"
    r = CliRunner().invoke(cell, ["skills", "ls", "--json"], env={"CELL_HOME": str(home)})
    assert r.exit_code == 3 and r.stdout == ""
    err = json.loads(r.stderr)
    assert err["kind"] == "not_found" and err["exit_code"] == 3
    assert f"{home} ($CELL_HOME) does not exist" in err["error"]
    assert not home.exists()


def test_the_suggested_command_creates_a_workspace_the_refused_command_then_reads(
        tmp_path: Path) -> None:
    home = tmp_path / "new"
    r = CliRunner().invoke(cell, ["runs", "ls", "--home", str(home)])
    suggested = r.stderr.split("`")[1]
    assert problem_of(suggested) is None
    made = CliRunner().invoke(cell, [*suggested.split()[1:], "--json"])
    assert made.exit_code == 0, made.stderr
    assert json.loads(made.stdout)["home"] == str(home)
    again = CliRunner().invoke(cell, ["runs", "ls", "--home", str(home), "--json"])
    assert again.exit_code == 0 and json.loads(again.stdout)["runs"] == []


def test_a_command_that_writes_creates_a_missing_home(tmp_path: Path) -> None:
    home = tmp_path / "fresh" / "ws"
    demo = tmp_path / "demo.csv"
    demo.write_text("t,q1\n" + "".join(f"{k / 50:.2f},{(k / 50) ** 2:.4f}\n"
                                       for k in range(51)))
    r = CliRunner().invoke(cell, ["skills", "fit", str(demo), "--name", "reach", "--home",
                                  str(home)])
    assert r.exit_code == 0, r.stderr
    ls = CliRunner().invoke(cell, ["skills", "ls", "--home", str(home), "--json"])
    assert [s["name"] for s in json.loads(ls.stdout)["skills"]] == ["reach"]


def test_the_default_workspace_is_created_on_first_use(tmp_path: Path) -> None:
    data = tmp_path / "xdg"
    r = CliRunner().invoke(cell, ["skills", "ls", "--json"],
                           env={"CELL_HOME": None, "XDG_DATA_HOME": str(data)})
    assert r.exit_code == 0, r.stderr
    assert json.loads(r.stdout)["skills"] == []
