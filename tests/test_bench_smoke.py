"""Smoke tests of the benchmarks in quick mode: ``bench/bench_skills.py``, ``bench_demos.py``
and ``bench_rate.py`` run, print their tables and goals and write their JSON result (into
``tmp_path``); where a benchmark's exit status follows its goals, the test checks that it does.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_bench_skills_quick_prints_tables(tmp_path: Path) -> None:
    out = tmp_path / "skills.json"
    env = {**os.environ, "COLUMNS": "160"}
    proc = subprocess.run(
        [sys.executable, str(ROOT / "bench" / "bench_skills.py"), "--quick", "--no-fail",
         "--out", str(out)],
        capture_output=True, text=True, timeout=120, cwd=tmp_path, env=env, check=False)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    text = proc.stdout
    for title in ("1. Thesis 4.3.1 replica", "2. Thesis 4.4 replica", "3. Speed",
                  "4. Reproduction accuracy", "Skills benchmark goals"):
        assert title in text, text
    assert "AL-DMP" in text and "status" in text
    result = json.loads(out.read_text())
    assert set(result["sections"]) == {"generalisation", "recognition", "speed", "accuracy"}
    statuses = {g["status"] for s in result["sections"].values() for g in s["goals"]}
    assert statuses <= {"PASS", "FAIL", "MISSING", "SKIPPED"}
    assert result["quick"] is True


def test_bench_demos_quick_prints_tables_and_can_fail(tmp_path: Path) -> None:
    """``bench/bench_demos.py --quick`` (issue 14): both tables, the goals, the load average;
    its exit status follows the goals (``--no-fail``: always 0)."""
    out = tmp_path / "demos.json"
    env = {**os.environ, "COLUMNS": "160"}
    proc = subprocess.run(
        [sys.executable, str(ROOT / "bench" / "bench_demos.py"), "--quick", "--out", str(out)],
        capture_output=True, text=True, timeout=300, cwd=tmp_path, env=env, check=False)
    text = proc.stdout
    for title in ("1. Measurement noise", "2. Thesis 4.4 replica with standstills",
                  "load average before", "mean path error at 0.1 mm noise"):
        assert title in text, text + proc.stderr
    result = json.loads(out.read_text())
    goals = [g for s in result["sections"].values() for g in s["goals"]]
    assert {g["status"] for g in goals} <= {"PASS", "FAIL", "MISSING"} and len(goals) == 4
    assert proc.returncode == (0 if all(g["status"] == "PASS" for g in goals) else 1)


def test_bench_rate_quick_checks_its_goals_and_can_fail(tmp_path: Path) -> None:
    """``bench/bench_rate.py --quick`` (issue 15): 3 X07 runs with the variation on and 3 off
    in the same process; the load average, the cost line and the KPI table are printed; the
    exit status follows the goals it prints; the runs with the variation on all finish."""
    out = tmp_path / "rate.json"
    proc = subprocess.run(
        [sys.executable, str(ROOT / "bench" / "bench_rate.py"), "--quick", "--json", str(out)],
        capture_output=True, text=True, timeout=600, cwd=tmp_path,
        env={**os.environ, "COLUMNS": "160"}, check=False)
    text = proc.stdout
    for line in ("load average before: ", "load average after: ",
                 "variation cost (fastest of 3 runs on / off - 1): ",
                 "variation model's own code: ", "heat_shield_height       3   100.0",
                 "screw_height             3   100.0"):
        assert line in text, text + proc.stderr
    result = json.loads(out.read_text())
    assert result["quick"] is True and len(result["cpu_on"]) == len(result["cpu_off"]) == 3
    assert 0.0 < result["model_seconds_per_run"] < 0.10 * min(result["cpu_on"])   # the goal
    goals = {g["name"]: g["status"] for g in result["goals"]}
    for name, status in goals.items():
        assert f"{status:<8}{name}" in text
    assert set(goals.values()) <= {"PASS", "FAIL", "SKIPPED"} and len(goals) == 6
    cost = goals["variation cost <= 10 % (CPU time, same process)"]
    assert cost == ("PASS" if result["cost"] <= 0.10 else "FAIL")       # checked, not skipped
    assert goals["every run with the variation on finished"] == "PASS"
    assert proc.returncode == (1 if "FAIL" in goals.values() else 0), text + proc.stderr
