"""``cell check|run|runs|graph`` end to end: CliRunner, and real concurrent processes."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
from click.testing import CliRunner

from console.cli import cell
from engine.behaviours.control import live_status
from engine.store import Database

CELL = Path(sys.executable).with_name("cell")

GOOD = """\
parameters:
  secs: {type: number, default: 0.5}
userdata:
  note: start
outcomes: [finished, failed]
states:
  settle:
    type: wait
    args: {seconds: $param.secs}
    transitions: {done: mark, failed: failed}
  mark:
    type: set_userdata
    args: {values: {note: done}}
    transitions: {done: finished, failed: failed}
"""

GATED = """\
outcomes: [finished, failed]
states:
  hold:
    type: wait
    args: {seconds: 0.0}
    transitions: {done: finished, failed: failed}
    autonomy: {done: full}
"""


@pytest.fixture
def home(tmp_path: Path) -> Path:
    folder = tmp_path / "home" / "behaviours"
    folder.mkdir(parents=True)
    (folder / "good.yaml").write_text(GOOD)
    (folder / "gated.yaml").write_text(GATED)
    (folder / "bad.yaml").write_text(GOOD.replace("done: mark", "done: mrak"))
    return tmp_path / "home"


def _cli(home: Path, *args: str) -> tuple[int, str, str]:
    r = CliRunner().invoke(cell, [*args, "--home", str(home)])
    return r.exit_code, r.stdout, r.stderr


def test_check_ok_and_errors_with_file_line_and_fix(home: Path) -> None:
    code, out, _ = _cli(home, "check", "good", "--cell", "fake")
    assert code == 0 and "ok (2 states)" in out
    code, _, err = _cli(home, "check", str(home / "behaviours" / "bad.yaml"), "--cell", "fake")
    assert code == 2
    assert "bad.yaml:10: outcome 'done' of state 'settle' goes to 'mrak'" in err
    assert "fix: did you mean 'mark'?" in err
    code, out, _ = _cli(home, "check", "bad", "--cell", "fake", "--json")
    doc = json.loads(out)
    assert doc["ok"] is False and doc["problems"][0]["line"] == 10


def test_run_then_runs_ls_show_and_graph(home: Path) -> None:
    code, out, err = _cli(home, "run", "good", "--cell", "fake", "--param", "secs=0.2",
                          "--json")
    assert code == 0, err
    doc = json.loads(out)
    assert doc["status"] == "finished" and doc["outcome"] == "finished" and doc["ok"]
    assert "settle --done--> mark" in err  # progress on stderr
    code, out, _ = _cli(home, "runs", "ls", "--json")
    runs = json.loads(out)["runs"]
    assert [r["status"] for r in runs] == ["finished"] and runs[0]["params"] == {"secs": 0.2}
    code, out, _ = _cli(home, "runs", "show", doc["run"], "--json")
    journal = json.loads(out)["journal"]
    assert [e["kind"] for e in journal][:2] == ["run_started", "state_entered"]
    code, out, _ = _cli(home, "graph", "good")
    assert code == 0 and out.startswith("stateDiagram-v2") and "settle --> mark: done" in out
    code, _, err = _cli(home, "run", "good", "--cell", "fake", "--param", "secs=fast")
    assert code == 2 and "expected a number" in err
    code, _, err = _cli(home, "run", "gated", "--cell", "fake", "--autonomy", "low")
    assert code == 1 and "--autonomy full" in err
    code, _, err = _cli(home, "run", "good", "--cell", "fake", "--repeat", "3")
    assert code == 0 and err.count("finished (finished)") == 3


def _spawn(home: Path, *args: str, env: dict[str, str] | None = None) -> subprocess.Popen[str]:
    return subprocess.Popen([str(CELL), *args, "--home", str(home)], text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            stdin=subprocess.DEVNULL, env={**os.environ, **(env or {})})


def _wait_for_request(home: Path, timeout: float = 20.0) -> dict[str, Any]:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        code, out, _ = _cli(home, "runs", "ls", "--json")
        runs = json.loads(out)["runs"] if code == 0 else []
        if runs and runs[-1]["status"] == "running" and any(
                d.get("requests") for d in live_status(Database(home / "store"))):
            return dict(runs[-1])
        time.sleep(0.05)
    raise AssertionError("the first run never asked the operator")


def test_two_concurrent_runs_one_is_refused_and_abort_works_across_processes(
        home: Path) -> None:
    first = _spawn(home, "run", "gated", "--cell", "fake", "--autonomy", "low",
                   "--operator", "store")
    try:
        run = _wait_for_request(home)
        second = subprocess.run([str(CELL), "run", "good", "--cell", "fake", "--home",
                                 str(home)], text=True, capture_output=True, timeout=60)
        assert second.returncode == 5
        assert f"cell busy: run {run['run']} by user" in second.stderr and " since " in \
            second.stderr
        code, out, err = _cli(home, "runs", "abort")
        assert code == 0, err
        _, err1 = first.communicate(timeout=30)
        assert first.returncode == 1 and "aborted" in err1
    finally:
        if first.poll() is None:
            first.kill()
    code, out, _ = _cli(home, "runs", "ls", "--json")
    assert [r["status"] for r in json.loads(out)["runs"]] == ["aborted"]


def test_confirm_from_another_process(home: Path) -> None:
    first = _spawn(home, "run", "gated", "--cell", "fake", "--autonomy", "low",
                   "--operator", "store", "--json")
    try:
        _wait_for_request(home)
        code, out, err = _cli(home, "runs", "confirm")
        assert code == 0 and "answered q1" in out, err
        out1, _ = first.communicate(timeout=30)
        assert first.returncode == 0 and json.loads(out1)["status"] == "finished"
    finally:
        if first.poll() is None:
            first.kill()


def test_killed_run_shows_as_interrupted_with_its_last_state(home: Path) -> None:
    """Issue 16, section 6: the dead holder of the cell is seen at once (its pid is gone), not
    after its lease (default 15 s) runs out, so the next run starts right away."""
    first = _spawn(home, "run", "gated", "--cell", "fake", "--autonomy", "low",
                   "--operator", "store")
    try:
        run = _wait_for_request(home)
        first.send_signal(signal.SIGKILL)
        first.wait(timeout=10)
    finally:
        if first.poll() is None:
            first.kill()
    code, out, _ = _cli(home, "runs", "show", run["run"], "--json")
    summary = json.loads(out)["summary"]
    assert summary["status"] == "interrupted" and summary["last_state"] == "hold"
    # the expired lock does not block the next run
    code, _, err = _cli(home, "run", "good", "--cell", "fake")
    assert code == 0, err


def test_usage_errors(home: Path) -> None:
    code, _, err = _cli(home, "run", "nothing", "--cell", "fake")
    assert code == 3 and "no behaviour named 'nothing'" in err and "good" in err
    code, _, err = _cli(home, "runs", "pause")
    assert code == 3 and "no run is active" in err
    code, _, err = _cli(home, "runs", "show", "R0")
    assert code == 3


def test_exit_codes_say_what_went_wrong(home: Path) -> None:
    """Not found is 3, an invalid behaviour 2 (its graph still drawn), a good graph 0."""
    assert _cli(home, "graph", "nothing")[0] == 3
    code, out, err = _cli(home, "graph", "bad")
    assert code == 2 and "stateDiagram-v2" in out
    assert "the behaviour is not valid" in err and "goes to 'mrak'" in err
    assert err.count("\n") == 1
    assert _cli(home, "graph", "good")[0] == 0
    code, _, err = _cli(home, "skills", "where-used", "x", "--behaviours", str(home / "nope"))
    assert code == 2 and "does not exist" in err


def test_sigterm_aborts_the_run_and_leaves_it_recorded(home: Path) -> None:
    first = _spawn(home, "run", "gated", "--cell", "fake", "--autonomy", "low",
                   "--operator", "store")
    try:
        run = _wait_for_request(home)
        first.send_signal(signal.SIGTERM)
        _, err = first.communicate(timeout=30)
    finally:
        if first.poll() is None:
            first.kill()
    assert first.returncode == 1 and "aborted" in err
    code, out, _ = _cli(home, "runs", "show", run["run"], "--json")
    doc = json.loads(out)
    assert doc["summary"]["status"] == "aborted"
    assert any(e.get("event") == "safe_stop" for e in doc["journal"])


def test_sigint_aborts_the_run_like_sigterm(home: Path) -> None:
    first = _spawn(home, "run", "gated", "--cell", "fake", "--autonomy", "low",
                   "--operator", "store", "--json")
    try:
        run = _wait_for_request(home)
        first.send_signal(signal.SIGINT)
        out, err = first.communicate(timeout=30)
    finally:
        if first.poll() is None:
            first.kill()
    assert first.returncode == 1 and json.loads(out)["status"] == "aborted"
    assert f"run {run['run']} aborted" in err and "KeyboardInterrupt: SIGINT" in err


def test_the_launch_option_is_hidden_and_a_stale_launch_id_only_notes(home: Path) -> None:
    code, out, _ = _cli(home, "run", "--help")
    assert code == 0 and "--launch" not in out and "--repeat" in out
    code, _, err = _cli(home, "run", "good", "--cell", "fake", "--launch", "L0")
    assert code == 0 and "note: could not report to launch L0: no launch 'L0'" in err
