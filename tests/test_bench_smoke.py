"""Smoke test of the skills benchmark: ``bench/bench_skills.py --quick --no-fail`` runs, prints
its tables and writes its JSON result (into ``tmp_path``)."""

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
