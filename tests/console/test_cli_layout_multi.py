"""`cell layout multistart` and `cell layout batch`: parallel layout runs, their jobs, bad input."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner

from console.cli import cell
from console.composition.layout import example_headlights_yaml, example_modular_yaml
from engine.jobs import JobQueue
from engine.store import SkillStore
from sim.layout.optimise import optimise
from sim.layout.problem import problem_from_dict


def _runner() -> CliRunner:
    return CliRunner(env={"CELL_CLUSTER": None})  # a site's default cluster must not leak in


def _problem_file(tmp_path: Path, name: str, n_workpieces: int) -> tuple[Path, dict]:
    text = example_modular_yaml(n_workpieces, 3, seed=0, bases="planar", base_box=None,
                                min_base_distance=0.28)
    path = tmp_path / name
    path.write_text(text)
    return path, yaml.safe_load(text)


def test_multistart_json_equals_the_serial_multistart(tmp_path: Path) -> None:
    path, d = _problem_file(tmp_path, "p.yaml", 2)
    out = tmp_path / "sol.json"
    res = _runner().invoke(cell, ["layout", "multistart", str(path), "--starts", "4", "--seed",
                                  "3", "--workers", "2", "--json", "--out", str(out)])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    serial = optimise(problem_from_dict(d), starts=4, seed=3)
    assert doc["status"] == "optimal" and doc["pool"] == "local" and doc["starts"] == 4
    assert doc["objective"] == serial.objective
    assert [r["objective"] for r in doc["runs"]] == [s["objective"] for s in serial.starts]
    objectives = [r["objective"] for r in doc["runs"]]
    assert doc["best_start"] == objectives.index(min(objectives))
    assert sorted(line.split(":")[0] for line in res.stderr.splitlines()) == \
        [f"start {k}/4" for k in range(1, 5)]
    check = _runner().invoke(cell, ["layout", "check", str(path), str(out), "--json"])
    assert check.exit_code == 0, check.output
    assert json.loads(check.stdout)["objective"] == pytest.approx(serial.objective, rel=1e-12)
    human = _runner().invoke(cell, ["layout", "multistart", str(path), "--starts", "2"])
    assert human.exit_code == 0 and "best: start" in human.stdout, human.output


def test_batch_of_two_problems(tmp_path: Path) -> None:
    p, dp = _problem_file(tmp_path, "p.yaml", 2)
    q, dq = _problem_file(tmp_path, "q.yaml", 1)
    out_dir = tmp_path / "solutions"
    res = _runner().invoke(cell, ["layout", "batch", str(p), str(q), "--starts", "2", "--seed",
                                  "1", "--workers", "2", "--json", "--out-dir", str(out_dir)])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["problems"] == 2 and doc["valid"] == 2 and doc["names"] == ["p.yaml", "q.yaml"]
    for d, r in zip((dp, dq), doc["results"], strict=True):
        assert r["objective"] == optimise(problem_from_dict(d), starts=2, seed=1).objective
    assert sorted(f.name for f in out_dir.iterdir()) == ["p.solution.json", "q.solution.json"]
    check = _runner().invoke(cell, ["layout", "check", str(q), str(out_dir / "q.solution.json")])
    assert check.exit_code == 0, check.output
    assert "problem 1/2" in res.stderr and "problem 2/2" in res.stderr


def test_submit_queues_jobs_of_the_right_kind(tmp_path: Path) -> None:
    p, dp = _problem_file(tmp_path, "p.yaml", 2)
    q, _ = _problem_file(tmp_path, "q.yaml", 1)
    home = str(tmp_path / "home")
    ms = _runner().invoke(cell, ["layout", "multistart", str(p), "--starts", "3", "--seed", "3",
                                 "--workers", "1", "--submit", "--home", home])
    assert ms.exit_code == 0, ms.output
    bt = _runner().invoke(cell, ["layout", "batch", str(p), str(q), "--starts", "1",
                                 "--submit", "--json", "--home", home])
    assert bt.exit_code == 0, bt.output
    queue = JobQueue(SkillStore(Path(home) / "store").db)
    ms_job, bt_job = queue.get(ms.stdout.strip()), queue.get(json.loads(bt.stdout)["job"]["id"])
    assert (ms_job.kind, bt_job.kind) == ("layout_multistart", "layout_batch")
    assert queue.params(ms_job.id)["starts"] == 3 and queue.params(ms_job.id)["cluster"] is None
    assert len(queue.params(bt_job.id)["problems"]) == 2
    run = _runner().invoke(cell, ["worker", "--once", "--home", home, "--executor", "inline"])
    assert run.exit_code == 0, run.output
    assert queue.get(ms_job.id).state == "succeeded" == queue.get(bt_job.id).state
    serial = optimise(problem_from_dict(dp), starts=3, seed=3)
    assert queue.result(ms_job.id)["objective"] == serial.objective
    sol = queue.result(ms_job.id)["solution"]     # the best start as a full layout
    assert sol["objective"] == pytest.approx(serial.objective, rel=1e-9)
    assert [h["name"] for h in sol["hexapods"]] == serial.hexapod_names
    assert [r["status"] for r in queue.result(bt_job.id)["results"]] == ["optimal", "optimal"]

    other = str(tmp_path / "home2")  # the cluster goes into the job, for `cell worker`
    ray = _runner().invoke(cell, ["layout", "multistart", str(p), "--cluster", "local",
                                  "--submit", "--home", other])
    assert ray.exit_code == 0, ray.output
    params = JobQueue(SkillStore(Path(other) / "store").db).params(ray.stdout.strip())
    assert params["cluster"] == "local" and params["starts"] == dp["solver"]["starts"]


def test_bad_input_is_one_line_and_exit_2(tmp_path: Path) -> None:
    good, _ = _problem_file(tmp_path, "p.yaml", 1)
    bad_yaml = tmp_path / "bad.yaml"
    bad_yaml.write_text("hexapod: [\n")
    collisions = tmp_path / "headlights.yaml"
    collisions.write_text(example_headlights_yaml(collisions=True))
    cases = [
        (["multistart", str(tmp_path / "missing.yaml")], "cannot read"),
        (["multistart", str(bad_yaml)], "not valid YAML"),
        (["multistart", str(good), "--starts", "0"], "--starts >= 1"),
        (["multistart", str(good), "--workers", "0"], "--workers >= 1"),
        (["multistart", str(collisions)], "collision constraints"),
        (["batch"], "at least one PROBLEM"),
        (["batch", str(good), str(tmp_path / "missing.yaml"), "--submit",
          "--home", str(tmp_path / "home")], "missing.yaml"),
        (["batch", str(good), "--starts", "0"], "--starts >= 1"),
    ]
    for args, words in cases:
        res = _runner().invoke(cell, ["layout", *args])
        assert res.exit_code == 2, (args, res.output)
        lines = res.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: ") and words in lines[0], lines
    res = _runner().invoke(cell, ["layout", "multistart", str(bad_yaml), "--json"])
    assert res.exit_code == 2 and json.loads(res.stderr)["kind"] == "bad_input"
    assert not (tmp_path / "home").exists() or not JobQueue(
        SkillStore(tmp_path / "home" / "store").db).list_jobs()
