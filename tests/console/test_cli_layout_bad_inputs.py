"""Bad input to ``cell layout`` is one line and exit 2, never a traceback, a crash or a hang
(issue 16, items 2 and 6): oversized and special files, alias bombs, non-UTF-8 text, numbers
outside physical ranges, unbounded sizes, broken meshes, degenerate hexapods and unwritable
outputs. One row per case: how the input is made, the command, the exit code and a fragment of
the message."""

from __future__ import annotations

import json
import os
import struct
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml
from click.testing import CliRunner

from console.cli import cell


def _cli(*args: str, env: dict[str, str] | None = None) -> tuple[int, str, str]:
    r = CliRunner().invoke(cell, ["layout", *args], env=env)
    assert r.exception is None or isinstance(r.exception, SystemExit), r.exception
    return r.exit_code, r.stdout, r.stderr


def _one_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if not ln.startswith("[layout]")]
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert "Traceback" not in err
    return lines[0]


@pytest.fixture(scope="module")
def modular() -> dict[str, Any]:
    code, out, _ = _cli("example", "modular", "-m", "2", "-n", "3")
    assert code == 0
    doc: dict[str, Any] = yaml.safe_load(out)
    return doc


@pytest.fixture(scope="module")
def headlights() -> dict[str, Any]:
    code, out, _ = _cli("example", "headlights")
    assert code == 0
    doc: dict[str, Any] = yaml.safe_load(out)
    return doc


def _write(tmp_path: Path, doc: dict[str, Any], name: str = "p.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(doc))
    return path


def _changed(doc: dict[str, Any], change: Callable[[dict[str, Any]], None]) -> dict[str, Any]:
    out: dict[str, Any] = json.loads(json.dumps(doc))
    change(out)
    return out


def _set(path: str, value: Any) -> Callable[[dict[str, Any]], None]:
    """A change setting the item at ``a.b[0].c`` to ``value``."""
    def change(d: dict[str, Any]) -> None:
        keys: list[Any] = []
        for part in path.split("."):
            name, _, rest = part.partition("[")
            keys.append(name)
            if rest:
                keys.append(int(rest.rstrip("]")))
        target: Any = d
        for k in keys[:-1]:
            target = target.setdefault(k, {}) if isinstance(k, str) else target[k]
        target[keys[-1]] = value
    return change


def _bomb(levels: int) -> str:
    """A "billion laughs" YAML prefix: ``name`` is text, the aliases fill ``generator``."""
    lines = ["generator:", "  l0: &l0 [lol, lol, lol, lol, lol, lol, lol, lol, lol]"]
    for k in range(1, levels):
        lines.append(f"  l{k}: &l{k} [" + ", ".join([f"*l{k - 1}"] * 9) + "]")
    return "\n".join(lines) + "\n"


_BAD_DOCS: list[tuple[str, Callable[[dict[str, Any]], None], str]] = [
    ("position 1e200", _set("workpieces[0].desired_pose", [1e200, 0, 0, 0, 0, 0]),
     "expected a value within +-100 m"),
    ("angle 1e308", _set("workpieces[0].anchors[0].pose", [0, 0, 0, 1e308, 0, 0]),
     "within +-100 rad"),
    ("bound 1e300", _set("hexapods[0].base_bounds", {"x": [-1e300, 1e300]}), "+-100 m"),
    ("integer of 400 digits", _set("workpieces[0].desired_pose", [10**400, 0, 0, 0, 0, 0]),
     "one of 401 digits"),
    ("max_iterations 1e12", _set("solver", {"max_iterations": 1e12}),
     "solver.max_iterations: expected an integer"),
    ("max_iterations 10**12", _set("solver", {"max_iterations": 10**12}),
     "$CELL_LAYOUT_MAX_ITERATIONS"),
    ("a million starts", _set("solver", {"starts": 1_000_000}),
     "solver.starts: expected at most 1,000, got 1000000; raise the limit with "
     "$CELL_LAYOUT_MAX_STARTS"),
    ("time limit 0", _set("solver", {"time_limit": 0}), "solver.time_limit: expected a number >"),
    ("time limit of years", _set("solver", {"time_limit": 1e9}), "$CELL_LAYOUT_MAX_TIME_LIMIT"),
    ("weight 1e300", _set("weights", {"orientation": 1e300}), "weights.orientation"),
    ("name a list", _set("name", ["x"] * 3), "name: expected text"),
    ("coincident base joints", _set("hexapod.base_joints", [[0.1, 0, 0]] * 2 + [
        [0, 0.1, 0], [-0.1, 0, 0], [0, -0.1, 0], [0.05, 0.05, 0]]), "coincident joints"),
    ("collinear top joints", _set("hexapod.top_joints", [[0.01 * k, 0, 0] for k in range(6)]),
     "six joints on one line"),
    ("zero-length leg", lambda d: d["hexapod"].update(
        neutral_height=0.25, top_joints=[[*row[:2], -0.25] if k == 0 else row for k, row in
                                         enumerate(d["hexapod"]["base_joints"])]),
     "zero-length leg"),
    ("parallel legs (singular platform)",
     lambda d: d["hexapod"].update(top_joints=d["hexapod"]["base_joints"]), "singular"),
    ("joints 1e6 m away", _set("hexapod.neutral_height", 1e6), "neutral_height <= 10 m"),
]


@pytest.mark.parametrize("case, change, words", _BAD_DOCS, ids=[c[0] for c in _BAD_DOCS])
def test_bad_problem_values_are_one_line_at_solve_and_submit(
        tmp_path: Path, modular: dict[str, Any], case: str,
        change: Callable[[dict[str, Any]], None], words: str) -> None:
    path = _write(tmp_path, _changed(modular, change))
    code, _, err = _cli("solve", str(path))
    assert code == 2 and words in _one_line(err), err
    r = CliRunner().invoke(cell, ["layout", "submit", str(path), "--home", str(tmp_path / "ws")])
    assert r.exit_code == 2 and words in _one_line(r.stderr), r.stderr


def test_a_thousand_workpieces_are_refused_with_the_limit(tmp_path: Path,
                                                          modular: dict[str, Any]) -> None:
    doc = _changed(modular, lambda d: d.update(workpieces=[
        {**d["workpieces"][0], "name": f"W{k}"} for k in range(1000)]))
    code, _, err = _cli("solve", str(_write(tmp_path, doc)))
    assert code == 2 and ("workpieces: expected at most 200 entries, got 1,000; split the "
                          "problem or raise the limit with $CELL_LAYOUT_MAX_WORKPIECES"
                          ) in _one_line(err)
    code, _, err = _cli("solve", str(tmp_path / "p.yaml"), "--starts", "5000")
    assert code == 2


def _text_cases(modular: dict[str, Any]) -> list[tuple[str, bytes, str]]:
    body = yaml.safe_dump({k: v for k, v in modular.items() if k != "generator"})
    return [
        ("non-UTF-8", b"name: caf\xe9\n" + body.encode(), "not UTF-8 text (byte 9)"),
        ("alias bomb", (_bomb(12) + body).encode(), "YAML aliases are expanded"),
        ("duplicate key", (body + "solver: {starts: 2}\n").encode(), "duplicate key 'solver'"),
        ("not YAML", b"hexapods: [\n", "not valid YAML"),
        ("a python tag", (body + "name: !!python/object:os.system x\n").encode(),
         "is not a plain value"),
    ]


@pytest.mark.parametrize("k", range(5))
def test_bad_problem_text_is_one_line_at_solve_and_submit(
        tmp_path: Path, modular: dict[str, Any], k: int) -> None:
    case, data, words = _text_cases(modular)[k]
    path = tmp_path / "p.yaml"
    path.write_bytes(data)
    code, _, err = _cli("solve", str(path))
    assert code == 2 and words in _one_line(err), (case, err)
    r = CliRunner().invoke(cell, ["layout", "submit", str(path), "--home", str(tmp_path / "ws")])
    assert r.exit_code == 2 and words in _one_line(r.stderr), (case, r.stderr)


def test_problem_files_are_refused_by_size_before_reading(tmp_path: Path,
                                                          modular: dict[str, Any]) -> None:
    code, _, err = _cli("solve", "/dev/zero")
    assert code == 2 and ("/dev/zero: the problem file is more than the 16 MiB a problem file "
                          "may have (read stopped there); raise the limit with "
                          "$CELL_LAYOUT_MAX_BYTES") in _one_line(err)
    path = _write(tmp_path, modular)
    size = path.stat().st_size
    code, _, err = _cli("solve", str(path), env={"CELL_LAYOUT_MAX_BYTES": "1000"})
    assert code == 2 and f"is {size:,} bytes, more than the 1,000 bytes" in _one_line(err)
    code, _, err = _cli("solve", str(path), env={"CELL_LAYOUT_MAX_BYTES": "lots"})
    assert code == 2 and "$CELL_LAYOUT_MAX_BYTES must be a positive integer" in _one_line(err)
    code, out, _ = _cli("solve", str(path), env={"CELL_LAYOUT_MAX_BYTES": str(size)})
    assert code == 0 and out.startswith("status: optimal")


def _stl_cases(tmp_path: Path) -> list[tuple[str, str]]:
    """(file name, expected words) of broken meshes written into ``tmp_path``."""
    (tmp_path / "empty.stl").write_bytes(b"")
    (tmp_path / "garbage.stl").write_bytes(os.urandom(60))
    header = b"\0" * 80 + struct.pack("<I", 10**6)
    (tmp_path / "lying.stl").write_bytes(header + b"\0" * 500)
    (tmp_path / "words.stl").write_bytes(b"solid x\nfacet normal 0 0 1\nouter loop\n"
                                         b"vertex 0 0 zero\nendloop\nendfacet\nendsolid x\n")
    tri = struct.pack("<12fH", 0, 0, 1, 1e30, 0, 0, 0, 1e30, 0, 0, 0, 1e30, 0)
    (tmp_path / "huge.stl").write_bytes(b"\0" * 80 + struct.pack("<I", 1) + tri)
    (tmp_path / "zero.stl").symlink_to("/dev/zero")
    (tmp_path / "folder.stl").symlink_to(tmp_path)
    (tmp_path / "dangling.stl").symlink_to(tmp_path / "nowhere.stl")
    return [("empty.stl", "shorter than the 84-byte header"),
            ("garbage.stl", "unreadable file"),
            ("lying.stl", "the header promises 1,000,000 triangles"),
            ("words.stl", "unreadable file"),
            ("huge.stl", "within +-100 m"),
            ("zero.stl", "to be a regular file, got a special file at /dev/zero"),
            ("folder.stl", "to be a regular file, got a folder"),
            ("dangling.stl", "got a symbolic link to"),
            ("missing.stl", "found neither")]


def test_broken_meshes_are_one_line_at_solve_check_and_submit(
        tmp_path: Path, headlights: dict[str, Any]) -> None:
    solution = tmp_path / "s.json"
    solution.write_text(json.dumps(_solution(headlights)))
    for name, words in _stl_cases(tmp_path):
        doc = _changed(headlights, _set("workpieces[0].mesh", name))
        path = _write(tmp_path, doc)
        code, _, err = _cli("solve", str(path))
        assert code == 2 and words in _one_line(err), (name, err)
        code, _, err = _cli("check", str(path), str(solution))
        assert code == 2 and words in _one_line(err), (name, err)
        r = CliRunner().invoke(cell, ["layout", "submit", str(path), "--home",
                                      str(tmp_path / "ws")])
        assert r.exit_code == 2 and words in _one_line(r.stderr), (name, r.stderr)


def _solution(problem: dict[str, Any]) -> dict[str, Any]:
    n = len(problem["hexapods"])
    return {"status": "optimal", "objective": 0.0,
            "hexapods": [{"name": h["name"], "base": [0.0] * 6} for h in problem["hexapods"]],
            "workpieces": [{"name": w["name"], "pose": [0.0] * 6, "theta": [0.0] * n,
                            "top_plates": [[0.0] * 6] * n} for w in problem["workpieces"]]}


@pytest.mark.parametrize("value", [1e308, 1e200, -1e150])
def test_check_of_a_far_away_base_is_bad_input_not_a_crash(
        tmp_path: Path, headlights: dict[str, Any], value: float) -> None:
    """Regression: FCL segfaulted (exit 139) on base[0] = 1e308; a real process shows it."""
    problem = _write(tmp_path, headlights)
    sol = _solution(headlights)
    sol["hexapods"][0]["base"][0] = value
    path = tmp_path / "s.json"
    path.write_text(json.dumps(sol))
    r = subprocess.run([sys.executable, "-c", "from console.cli import cell; cell()", "layout",
                        "check", str(problem), str(path)], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert ("solution.hexapods[].base: expected values within +-100 m"
            in _one_line(r.stderr))
    sol["hexapods"][0]["base"][0] = 0.1          # the same solution, in range, is checked
    path.write_text(json.dumps(sol))
    r = subprocess.run([sys.executable, "-c", "from console.cli import cell; cell()", "layout",
                        "check", str(problem), str(path)], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 1 and r.stdout.startswith("NOT valid"), r.stderr


@pytest.mark.parametrize("change, words", [
    (lambda s: s.update(objective="abc"), "malformed figure"),
    (lambda s: s["workpieces"][0].update(theta=[1e9, 0, 0]), "theta: expected values within"),
    (lambda s: s.update(margins=[1]), "solution.margins: expected a JSON object"),
    (lambda s: s["hexapods"][0].update(base=[float("nan")] * 6), "NaN"),
])
def test_bad_solution_files_are_one_line(tmp_path: Path, modular: dict[str, Any],
                                         change: Callable[[dict[str, Any]], None],
                                         words: str) -> None:
    problem = _write(tmp_path, modular)
    sol = _solution(modular)
    change(sol)
    path = tmp_path / "s.json"
    path.write_text(json.dumps(sol))
    code, _, err = _cli("check", str(problem), str(path))
    assert code == 2 and words in _one_line(err), err
    path.write_text("[" * 100_000)
    code, _, err = _cli("check", str(problem), str(path))
    assert code == 2 and "nested too deeply" in _one_line(err)
    code, _, err = _cli("check", str(problem), "/dev/zero")
    assert code == 2 and "more than the 16 MiB a solution file may have" in _one_line(err)
    code, _, err = _cli("check", str(problem), str(path), "--tol", "nan")
    assert code == 2 and "--tol" in _one_line(err)


@pytest.mark.parametrize("args, words", [
    (("--out", "missing/s.json"), "--out {tmp}/missing/s.json: folder {tmp}/missing does not "
                                  "exist; create it first"),
    (("--plot", "missing/p.png"), "folder {tmp}/missing does not exist"),
    (("--plot", "p.txt"), "expected a file ending in .png or .svg or .pdf"),
    (("--time-limit", "-1"), "--time-limit: expected a number > 0.0"),
])
def test_solve_checks_its_outputs_before_solving(tmp_path: Path, modular: dict[str, Any],
                                                 args: tuple[str, str], words: str) -> None:
    problem = _write(tmp_path, modular)
    option, value = args
    value = value if value.startswith("-") else str(tmp_path / value)
    code, _, err = _cli("solve", str(problem), option, value)
    assert code == 2 and words.format(tmp=tmp_path) in _one_line(err), err
    assert "start 1/1" not in err          # refused before the solve, not after it


def test_plan_checks_its_plot_before_planning(tmp_path: Path, modular: dict[str, Any]) -> None:
    problem = _write(tmp_path, modular)
    code, _, err = _cli("plan", str(problem), str(tmp_path / "none.json"), "--from", "W1",
                        "--to", "W2", "--plot", str(tmp_path / "missing" / "p.png"))
    assert code == 2 and "does not exist; create it first" in _one_line(err)


def test_a_solve_stopped_by_its_time_limit_keeps_the_best_layout(
        tmp_path: Path, modular: dict[str, Any]) -> None:
    problem = _write(tmp_path, _changed(modular, _set("solver", {"starts": 50,
                                                                 "time_limit": 0.3})))
    code, out, err = _cli("solve", str(problem), "--json")
    doc = json.loads(out)
    assert code == 1 and doc["status"] == "time_limit", err
    limit = doc["extra"]["time_limit"]
    assert limit["seconds"] == 0.3 and limit["starts"] == 50 and limit["starts_done"] < 50
    assert doc["solve_seconds"] < 5.0 and len(doc["hexapods"]) == 3
    assert "time limit of 0.3 s reached" in err
    code, out, _ = _cli("solve", str(problem), "--time-limit", "1e-6")
    assert code == 1 and out.startswith("status: time_limit")
    assert "stopped at the time limit of 1e-06 s after 1/50 start(s)" in out


def test_multistart_and_batch_check_their_outputs_before_solving(
        tmp_path: Path, modular: dict[str, Any]) -> None:
    problem = _write(tmp_path, modular)
    home = str(tmp_path / "ws")
    code, _, err = _cli("multistart", str(problem), "--out", str(tmp_path / "no" / "s.json"),
                        "--home", home)
    assert code == 2 and "does not exist; create it first" in _one_line(err)
    (tmp_path / "afile").write_text("")
    code, _, err = _cli("batch", str(problem), "--out-dir", str(tmp_path / "afile" / "sub"),
                        "--home", home)
    assert code == 2 and "cannot create the folder (Not a directory)" in _one_line(err)
    code, _, err = _cli("multistart", str(problem), "--starts", "100000", "--home", home)
    assert code == 2 and "Expected --starts <= 1,000, got 100,000" in _one_line(err)


@pytest.mark.parametrize("args, words", [
    (("-m", "100000000"), "--workpieces: expected at most 200, got 100,000,000"),
    (("--box", "nan"), "--box: expected a half width within (0, 100] m, got nan"),
    (("--min-base-distance", "1e308"), "--min-base-distance: expected a distance within"),
])
def test_example_sizes_are_bounded(args: tuple[str, str], words: str) -> None:
    code, out, err = _cli("example", "modular", *args)
    assert code == 2 and words in _one_line(err) and out == ""
