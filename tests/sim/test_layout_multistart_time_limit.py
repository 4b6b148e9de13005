"""``solver.time_limit`` bounds a whole multi-start, not only each start (issue 16, item 2).

Seen: ``cell layout multistart`` with many starts ran every start to its own limit, without
any overall bound. Now every start shares one deadline: running starts stop at it, the others
are not started, the status is ``time_limit`` and the best valid start so far is kept.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml
from click.testing import CliRunner

from console.cli import cell
from console.composition.layout import example_modular_yaml
from sim.layout.modular import modular_problem
from sim.layout.multistart import NOT_STARTED, multistart, solution_from_multistart, solve_start
from sim.layout.problem import problem_to_dict
from sim.layout.start import start_points
from sim.layout.tasks import serial_map

#: Enough starts that, unbounded, they would take far longer than the limits used here.
MANY = 400


def _cache() -> Callable[[str, Callable[[], Any]], Any]:
    kept: dict[str, Any] = {}

    def cache(key: str, build: Callable[[], Any]) -> Any:
        if key not in kept:
            kept[key] = build()
        return kept[key]
    return cache


def test_the_time_limit_bounds_the_whole_multistart_and_keeps_the_best_start() -> None:
    problem = modular_problem(2, 3, seed=0, bases="planar", min_base_distance=0.28)
    d = problem_to_dict(problem)
    d["solver"]["time_limit"] = 1.5
    doc = {"problem": d, "source": None}
    cache = _cache()
    warm = solve_start({**doc, "x0": start_points(problem, 1, 0)[0].tolist(), "start": 0},
                       cache)                        # the programme is built before the clock
    assert warm["valid"]
    t0 = time.monotonic()
    out = multistart(doc, starts=MANY, seed=0, map_fn=serial_map, cache=cache)
    wall = time.monotonic() - t0
    assert wall < 1.5 + 1.0, wall
    assert out["status"] == "time_limit" and out["starts"] == MANY
    statuses = [r["status"] for r in out["runs"]]
    done = out["time_limit"]["starts_done"]
    assert 1 <= done < MANY and statuses.count(NOT_STARTED) >= MANY - done - 1
    assert out["time_limit"] == {"seconds": 1.5, "starts_done": done, "starts": MANY,
                                 "best_valid": True}
    ran = [r for r in out["runs"] if r["valid"]]
    assert out["best_start"] == min(ran, key=lambda r: r["objective"])["start"]
    solution = solution_from_multistart(doc, out)
    assert solution is not None and solution.status == "time_limit"
    assert solution.max_violation <= 1e-8 and solution.extra["time_limit"]["best_valid"]


def test_cli_multistart_stops_at_time_limit_and_says_so(tmp_path: Path) -> None:
    path = tmp_path / "p.yaml"
    d = yaml.safe_load(example_modular_yaml(2, 3, seed=0, bases="planar", base_box=None,
                                            min_base_distance=0.28))
    path.write_text(yaml.safe_dump(d))
    runner = CliRunner(env={"CELL_CLUSTER": None})
    t0 = time.monotonic()
    res = runner.invoke(cell, ["layout", "multistart", str(path), "--starts", str(MANY),
                               "--workers", "1", "--time-limit", "3", "--json",
                               "--home", str(tmp_path / "ws")])
    wall = time.monotonic() - t0
    assert res.exit_code == 1, res.output
    doc = json.loads(res.stdout)
    assert doc["status"] == "time_limit" and doc["time_limit"]["seconds"] == 3.0
    assert doc["time_limit"]["starts_done"] < MANY
    assert wall < 3.0 + 45.0, wall        # plus starting a worker process and building once
    human = runner.invoke(cell, ["layout", "multistart", str(path), "--starts", str(MANY),
                                 "--workers", "1", "--time-limit", "0.01"])
    assert human.exit_code == 1
    lines = [ln for ln in human.stdout.splitlines() if "time limit" in ln]
    assert len(lines) == 1 and lines[0].startswith("stopped at the time limit of 0.01 s after ")
    assert "raise solver.time_limit or --time-limit for more" in lines[0]


@pytest.mark.parametrize("value, words", [
    ("0", "--time-limit"), ("-1", "--time-limit"), ("1e12", "expected at most"),
])
def test_a_bad_time_limit_is_refused_before_any_start(tmp_path: Path, value: str,
                                                      words: str) -> None:
    path = tmp_path / "p.yaml"
    path.write_text(example_modular_yaml(1, 3, seed=0, bases="planar", base_box=None,
                                         min_base_distance=0.28))
    res = CliRunner().invoke(cell, ["layout", "multistart", str(path), "--time-limit", value,
                                    "--home", str(tmp_path / "ws")])
    assert res.exit_code == 2 and words in res.stderr and res.stderr.count("\n") == 1, \
        res.output
