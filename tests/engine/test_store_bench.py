"""Smoke test of the store benchmark: ``bench/bench_store.py --quick`` runs and reports."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_bench_store_quick(tmp_path: Path) -> None:
    out = tmp_path / "store.json"
    proc = subprocess.run([sys.executable, str(ROOT / "bench" / "bench_store.py"), "--quick",
                           "--no-fail", "--out", str(out)], capture_output=True, text=True,
                          timeout=120, cwd=tmp_path, check=False)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "get cold" in proc.stdout and "goals at 500 skills" in proc.stdout
    result = json.loads(out.read_text())
    assert set(result["results"]) == {"100", "500"}
    assert {"get", "put", "names"} <= set(result["results"]["500"])
