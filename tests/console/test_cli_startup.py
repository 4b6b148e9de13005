"""The command line answers at once (issue 13): ``cell --help`` and ``cell skills ls`` import
none of the heavy libraries, every group's help still works, ``cell --help`` shows every
command with the line its docstring gives, and the lazily loaded packages keep their names.

The import checks run the real ``cell`` main in a fresh interpreter and read its
``sys.modules`` after the command finished.
"""

from __future__ import annotations

import importlib
import json
import os
import pkgutil
import subprocess
import sys
from pathlib import Path

import click
import numpy as np
import pytest
from click.testing import CliRunner

import console.commands
from console.cli import COMMANDS, SKILLS_MOTION_COMMANDS, cell
from console.commands import LazyCommand
from engine.store import Skill, SkillStore
from engine.workspace import open_workspace
from skills.aldmp import ALDMP

ROOT = Path(__file__).resolve().parents[2]
#: Libraries a listing or the help never needs (each costs 0.1-1.8 s to import).
HEAVY = ("scipy", "sklearn", "pybullet", "pinocchio", "casadi", "textual", "matplotlib", "ray",
         "fcl")
MARK = "@@loaded-modules "
#: Runs ``cell ARGS`` through its main, then prints the heavy modules it loaded.
WRAPPER = f"""
import json, sys
from console.cli import main
sys.argv = ["cell", *json.loads(sys.argv[1])]
code = 0
try:
    main()
except SystemExit as exc:
    code = exc.code
sys.stdout.flush()
print({MARK!r} + json.dumps({{"code": code, "loaded": sorted(
    m for m in {(*HEAVY, "numpy")!r} if m in sys.modules)}}))
"""


def run_cell(args: list[str], home: Path) -> tuple[int, list[str], str]:
    """``(exit code, heavy modules loaded, output)`` of ``cell ARGS`` in a fresh interpreter."""
    env = {**os.environ, "CELL_HOME": str(home), "COLUMNS": "80"}
    proc = subprocess.run([sys.executable, "-c", WRAPPER, json.dumps(args)], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=120, check=False)
    out, _, tail = proc.stdout.rpartition(MARK)
    assert tail, f"the wrapper printed no module list; stderr: {proc.stderr[-2000:]}"
    info = json.loads(tail)
    return info["code"], info["loaded"], out + proc.stderr


def python_imports(code: str) -> tuple[list[str], str]:
    """Heavy modules loaded by ``code`` in a fresh interpreter, and its stderr."""
    probe = f"{code}\nimport sys\nprint(sorted(m for m in {HEAVY!r} if m in sys.modules))"
    proc = subprocess.run([sys.executable, "-c", probe], cwd=ROOT, capture_output=True,
                          text=True, timeout=120, check=True)
    return eval(proc.stdout.strip().splitlines()[-1]), proc.stderr


def test_cell_help_imports_no_heavy_module_not_even_numpy(tmp_path: Path) -> None:
    code, loaded, out = run_cell(["--help"], tmp_path)
    assert code == 0, out
    assert loaded == [], f"cell --help imported {loaded}"
    for name in COMMANDS:
        assert f"\n  {name} " in out, f"{name} missing from cell --help:\n{out}"


def test_cell_skills_ls_imports_no_skill_maths_simulation_or_ui(tmp_path: Path) -> None:
    store = SkillStore(open_workspace(str(tmp_path)).store_dir)
    t = np.linspace(0.0, 1.0, 50)
    y = np.stack([np.sin(t), t**2], axis=1)
    store.put(Skill("bulb_insert", "aldmp",
                    ALDMP.fit(t, y, n_weights=5, n_speed_weights=5).to_dict()))
    store.put(Skill("home_pose", "joint_pose", {"q": [0.0] * 7}))
    code, loaded, out = run_cell(["skills", "ls"], tmp_path)
    assert code == 0, out
    assert not set(loaded) & set(HEAVY), f"cell skills ls imported {loaded}"
    assert "2 skills" in out and "bulb_insert" in out and "home_pose" in out, out
    code, loaded, out = run_cell(["skills", "ls", "--json"], tmp_path)
    assert code == 0, out
    assert not set(loaded) & set(HEAVY), f"cell skills ls --json imported {loaded}"
    names = [s["name"] for s in json.loads(out.splitlines()[0])["skills"]]
    assert sorted(names) == ["bulb_insert", "home_pose"]


def test_cell_help_lists_every_command_with_its_docstring_line(tmp_path: Path) -> None:
    """The summaries kept for the lazy commands give the same help as the commands."""
    _, _, lazy_out = run_cell(["--help"], tmp_path)
    ctx = click.Context(cell)
    for name in cell.list_commands(ctx):         # load every command here
        assert cell.get_command(ctx, name) is not None
    # COLUMNS=80 gives click's formatter 78 columns
    eager = CliRunner().invoke(cell, ["--help"], terminal_width=78)
    assert eager.exit_code == 0, eager.output
    assert lazy_out == eager.output


@pytest.mark.parametrize("table", [COMMANDS, SKILLS_MOTION_COMMANDS],
                         ids=["cell", "cell skills"])
def test_lazy_summary_is_the_commands_own_help(table: dict[str, LazyCommand]) -> None:
    for name, entry in table.items():
        loaded = entry.load()
        stand_in = click.Command(name, help=entry.summary)
        for limit in (20, 45, 60, 74, 200):
            assert stand_in.get_short_help_str(limit) == loaded.get_short_help_str(limit), (
                f"the summary of {name!r} in console.cli differs from its docstring")


def _groups(group: click.Group, path: list[str]) -> list[list[str]]:
    ctx = click.Context(group)
    out = [path]
    for name in group.list_commands(ctx):
        sub = group.get_command(ctx, name)
        if isinstance(sub, click.Group):
            out += _groups(sub, [*path, name])
        else:
            out.append([*path, name])
    return out


def test_every_group_and_command_help_works() -> None:
    runner = CliRunner()
    paths = _groups(cell, [])
    assert ["skills", "ls"] in paths and ["skills", "fit"] in paths
    assert ["layout", "submit"] in paths and ["layout", "example", "search"] in paths
    for path in paths:
        result = runner.invoke(cell, [*path, "--help"], terminal_width=80)
        assert result.exit_code == 0, f"cell {' '.join(path)} --help: {result.output}"
        assert f"Usage: cell {' '.join(path)}".rstrip() in result.output, result.output


def test_skills_package_loads_its_classes_when_asked() -> None:
    loaded, _ = python_imports("import skills.errors")
    assert loaded == []
    loaded, _ = python_imports("from skills import ALDMP, SkillFamily\nassert ALDMP.fit")
    assert "scipy" in loaded
    import skills

    assert {n: getattr(skills, n).__name__ for n in skills.__all__ if n != "errors"} == {
        "ALDMP": "ALDMP", "DMP": "DMP", "CartesianDMP": "CartesianDMP",
        "SkillFamily": "SkillFamily", "SkillRecognizer": "SkillRecognizer",
        "Trajectory": "Trajectory"}
    assert set(skills.__all__) <= set(dir(skills))
    with pytest.raises(AttributeError, match="no attribute 'Nope'"):
        _ = skills.Nope  # type: ignore[attr-defined]


def test_sim_packages_import_no_physics_until_used() -> None:
    loaded, _ = python_imports(
        "import sim, sim.cell, sim.robot, sim.robot.urdf, sim.robot.params\n"
        "from importlib.resources import files\nfiles('sim.cell').joinpath('data')")
    assert loaded == []
    import sim.cell
    import sim.robot

    for pkg in (sim.cell, sim.robot):
        for name in pkg.__all__:
            assert getattr(pkg, name) is not None
        assert set(pkg.__all__) <= set(dir(pkg))


def test_pybullet_build_time_stays_off_stderr_when_sim_imports_it() -> None:
    """Regression: pybullet prints its build time on import; the simulation's import of it
    must not reach a command's stderr (JSON error documents go there)."""
    loaded, err = python_imports("import sim.robot.bullet")
    assert "pybullet" in loaded
    assert "build time" not in err, err
    # the console looks pybullet up before anything imports it: that must not use the hook up
    loaded, err = python_imports("import importlib.util\nimport sim\n"
                                 "assert importlib.util.find_spec('pybullet')\n"
                                 "import sim.robot.bullet")
    assert "pybullet" in loaded
    assert "build time" not in err, err


def _reachable(group: click.Group) -> list[click.Command]:
    ctx = click.Context(group)
    out: list[click.Command] = [group]
    for name in group.list_commands(ctx):
        sub = group.get_command(ctx, name)
        assert sub is not None, name
        out += _reachable(sub) if isinstance(sub, click.Group) else [sub]
    return out


def test_every_command_defined_in_console_commands_is_reachable_from_cell() -> None:
    """A command written in a module of console.commands but missing from the lazy tables of
    console.cli (or registered where nothing calls it) would silently vanish from ``cell``."""
    reachable = {id(c) for c in _reachable(cell)}
    defined = {}
    for mod in pkgutil.iter_modules(console.commands.__path__):
        module = importlib.import_module(f"console.commands.{mod.name}")
        defined.update({f"{mod.name}.{k}": v for k, v in vars(module).items()
                        if isinstance(v, click.Command) and v.callback is not None
                        and v.callback.__module__ == module.__name__})
    assert defined, "no commands found"
    missing = sorted(k for k, v in defined.items() if id(v) not in reachable)
    assert missing == [], f"not reachable from `cell`: {missing}"
