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
