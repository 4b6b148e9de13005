"""``cell layout``: exit codes, messages and the solve -> check round trip."""

from __future__ import annotations

import json
from pathlib import Path

import yaml
from click.testing import CliRunner

from console.cli import cell


def _run(*args: str) -> tuple[int, str, str]:
    result = CliRunner().invoke(cell, ["layout", *args])
    return result.exit_code, result.stdout, result.stderr


def _example(tmp_path: Path, *extra: str) -> Path:
    code, out, _ = _run("example", "modular", "-m", "2", "-n", "3", "--seed", "1", *extra)
    assert code == 0
    path = tmp_path / "problem.yaml"
    path.write_text(out)
    return path


def test_solve_then_check(tmp_path: Path) -> None:
    problem = _example(tmp_path)
    sol = tmp_path / "solution.json"
    code, out, err = _run("solve", str(problem), "--out", str(sol), "--starts", "2")
    assert code == 0, err
    assert out.startswith("status: optimal")
    assert "[layout] start 2/2" in err  # progress on stderr
    data = json.loads(sol.read_text())
    assert data["status"] == "optimal" and data["max_violation"] <= 1e-8
    assert len(data["workpieces"][0]["top_plates"]) == 3
    code, out, _ = _run("check", str(problem), str(sol))
    assert code == 0 and out.startswith("valid")


def test_solve_json_on_stdout(tmp_path: Path) -> None:
    code, out, _ = _run("solve", str(_example(tmp_path)), "--json")
    assert code == 0
    assert set(json.loads(out)) >= {"status", "objective", "iterations", "build_seconds",
                                    "solve_seconds", "hexapods", "workpieces", "margins",
                                    "max_violation", "binding"}


def test_check_rejects_a_tampered_solution(tmp_path: Path) -> None:
    problem = _example(tmp_path)
    sol = tmp_path / "solution.json"
    assert _run("solve", str(problem), "--out", str(sol))[0] == 0
    data = json.loads(sol.read_text())
    data["hexapods"][0]["base"][0] += 0.2  # move a base: top plates and margins change
    sol.write_text(json.dumps(data))
    code, out, _ = _run("check", str(problem), str(sol))
    assert code == 1 and out.startswith("NOT valid")


def test_infeasible_problem_exits_1_with_binding(tmp_path: Path) -> None:
    problem = _example(tmp_path)
    d = yaml.safe_load(problem.read_text())
    for a in d["workpieces"][1]["anchors"]:
        a["pose"][0] *= 3.0
        a["pose"][1] *= 3.0
    problem.write_text(yaml.safe_dump(d))
    code, out, _ = _run("solve", str(problem), "--json")
    assert code == 1
    data = json.loads(out)
    assert data["status"] == "infeasible" and data["binding"]
    assert {"hexapod", "workpiece", "leg", "limit", "excess"} <= set(data["binding"][0])


def test_malformed_problem_exits_2_with_one_line(tmp_path: Path) -> None:
    problem = _example(tmp_path)
    d = yaml.safe_load(problem.read_text())
    d["workpieces"][0]["anchors"][1]["pose"] = [0, 0, 0]
    problem.write_text(yaml.safe_dump(d))
    code, _, err = _run("solve", str(problem))
    assert code == 2
    assert err.strip() == ("error: workpieces[0].anchors[1].pose: expected 6 numbers "
                           "[x, y, z, a, b, g] (m, rad), got 3 values")
    code, _, err = _run("solve", str(tmp_path / "missing.yaml"))
    assert code == 2 and "cannot read the problem file" in err


def test_example_headlights_is_a_valid_problem(tmp_path: Path) -> None:
    code, out, _ = _run("example", "headlights", "--no-collisions")
    assert code == 0
    d = yaml.safe_load(out)
    assert [w["name"] for w in d["workpieces"]] == ["X07", "X82"]


def test_plan_between_two_workpieces(tmp_path: Path) -> None:
    problem = _example(tmp_path)
    sol = tmp_path / "solution.json"
    assert _run("solve", str(problem), "--out", str(sol))[0] == 0
    names = [w["name"] for w in json.loads(sol.read_text())["workpieces"]]
    code, out, _ = _run("plan", str(problem), str(sol), "--from", names[0], "--to", names[1],
                        "--json")
    assert code in (0, 1)
    plan = json.loads(out)
    assert plan["status"] in ("ok", "refused") and len(plan["hexapods"]) == 3
    code, _, err = _run("plan", str(problem), str(sol), "--from", names[0], "--to", "nope")
    assert code == 2 and "nope" in err


def test_solve_writes_a_plot(tmp_path: Path) -> None:
    png = tmp_path / "layout.png"
    code, _, err = _run("solve", str(_example(tmp_path)), "--plot", str(png))
    assert code == 0, err
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_accept_stores_the_layout_of_a_job_and_refuses_a_batch(tmp_path: Path) -> None:
    """`cell layout accept JOB`: a new version of the cell's layout in the store (the same use
    case as the Jobs screen's accept); cell.yaml is not written."""
    from engine.jobs import JobQueue
    from engine.operations.layouts import accepted
    from engine.store import SkillStore

    problem = _example(tmp_path)
    sol = tmp_path / "solution.json"
    code, _, err = _run("solve", str(problem), "--out", str(sol))
    assert code == 0, err
    home = tmp_path / "home"
    store = SkillStore(home / "store")
    queue = JobQueue(store.db)
    ids = []
    for kind, result in (("layout", json.loads(sol.read_text())),
                         ("layout_batch", {"problems": 1, "results": []})):
        ids.append(queue.submit(kind, {"problem": {}}, label="problem.yaml").id)
        claim = queue.pick("test-worker")
        assert claim is not None
        queue.finish(claim, "succeeded", result=result)
    res = CliRunner().invoke(cell, ["layout", "accept", ids[0], "--json", "--home", str(home)])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)["accepted"]
    assert (doc["version"], doc["job"], doc["kind"]) == (1, ids[0], "layout")
    assert accepted(store) == (1, json.loads(sol.read_text()))
    human = CliRunner().invoke(cell, ["layout", "accept", ids[0], "--home", str(home)])
    assert human.exit_code == 0 and "accepted as version 2" in human.stdout
    for job, code in ((ids[1], 2), ("j-none", 3)):
        bad = CliRunner().invoke(cell, ["layout", "accept", job, "--home", str(home)])
        assert bad.exit_code == code, bad.output
        assert len(bad.stderr.strip().splitlines()) == 1
    assert not (home / "cell.yaml").exists()
