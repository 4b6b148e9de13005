"""`cell layout search`, `cell layout example search`, the search job, parallel multi-start."""

from __future__ import annotations

import json
from pathlib import Path

import yaml
from click.testing import CliRunner

from console.cli import cell
from console.composition.layout import example_modular_yaml
from engine.jobs import JobQueue
from engine.parallel import LocalPool, warm
from engine.store import SkillStore
from sim.layout.multistart import multistart, solve_batch
from sim.layout.optimise import optimise
from sim.layout.problem import problem_from_dict


def _search_file(tmp_path: Path) -> Path:
    text = CliRunner().invoke(cell, ["layout", "example", "search"]).output
    d = yaml.safe_load(text)
    assert d["sequence"] == "screw_side" and d["component"] == "tool_rack"
    assert len(d["grid"]) == 2 and d["grid"]["x"]["step"] > 0
    d["grid"] = {"x": [0.0, 0.3]}                # the rack 0.3 m nearer the robot's base
    path = tmp_path / "search.yaml"
    path.write_text(yaml.safe_dump(d))
    return path


def test_search_json_and_plot(tmp_path: Path) -> None:
    path = _search_file(tmp_path)
    res = CliRunner().invoke(cell, ["layout", "search", str(path), "--json", "--workers", "2",
                                    "--plot", str(tmp_path / "hm.png"),
                                    "--home", str(tmp_path / "home")])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["placements"] == 2 and doc["succeeded"] == 2 and doc["pool"] == "local"
    assert doc["best"]["offset"] == [0.3, 0.0] and doc["current"]["offset"] == [0.0, 0.0]
    assert doc["improvement"]["cycle_time"] > 2.0 and doc["improvement"]["torque_sum"] > 0
    assert (tmp_path / "hm.png").stat().st_size > 5000
    bad = CliRunner().invoke(cell, ["layout", "search", str(tmp_path / "missing.yaml")])
    assert bad.exit_code == 2 and "search file" in bad.output


def test_search_table_and_terminal_heat_map_show_the_failure(tmp_path: Path) -> None:
    path = _search_file(tmp_path)
    d = yaml.safe_load(path.read_text())
    d["grid"] = {"x": [-0.9, 0.0]}                # the rack out of the arm's reach
    path.write_text(yaml.safe_dump(d))
    res = CliRunner().invoke(cell, ["layout", "search", str(path), "--workers", "1",
                                    "--home", str(tmp_path / "home")], terminal_width=200)
    assert res.exit_code == 0, res.output
    out = res.stdout
    assert "x reach" in out and "unreachable (1x, e.g. at (-0.90, +0.00) m)" in out
    assert "leaves the arm's reach" in out and "best placement: offset (+0.000, +0.000)" in out


def test_search_as_a_job(tmp_path: Path) -> None:
    path = _search_file(tmp_path)
    home = str(tmp_path / "home")
    sub = CliRunner().invoke(cell, ["layout", "search", str(path), "--submit", "--workers", "1",
                                    "--home", home])
    assert sub.exit_code == 0, sub.output
    job_id = sub.stdout.strip()
    run = CliRunner().invoke(cell, ["worker", "--once", "--home", home, "--executor", "inline"])
    assert run.exit_code == 0, run.output
    queue = JobQueue(SkillStore(Path(home) / "store").db)
    job = queue.get(job_id)
    assert job.state == "succeeded", job
    result = queue.result(job_id)
    assert result["succeeded"] == 2 and len(result["rows"]) == 2


def test_parallel_multistart_equals_serial_and_batch() -> None:
    d = yaml.safe_load(example_modular_yaml(2, 3, seed=0, bases="planar", base_box=None,
                                            min_base_distance=0.28))
    serial = optimise(problem_from_dict(d), starts=4, seed=3)
    with LocalPool(2) as pool:
        par = multistart({"problem": d, "source": None}, starts=4, seed=3, map_fn=pool.map,
                         cache=warm)
        batch = solve_batch([{"problem": d, "source": None, "starts": 2, "seed": 1}] * 2,
                            map_fn=pool.map)
    assert par["status"] == "optimal" and par["objective"] == serial.objective
    assert [r["objective"] for r in par["runs"]] == [s["objective"] for s in serial.starts]
    assert [r["status"] for r in batch["results"]] == ["optimal", "optimal"]
