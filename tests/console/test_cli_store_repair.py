"""``cell skills store check|recover`` through real ``cell`` subprocesses (issue 16 §3): exit
codes, one-line messages, and that the commands they suggest work."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from engine.store import Skill, SkillStore
from engine.store.records import current_file

CELL = Path(sys.executable).with_name("cell")


def _cell(home: Path, *args: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "CELL_HOME": str(home)}
    return subprocess.run([str(CELL), *args], env=env, capture_output=True, text=True,
                          timeout=120, check=False)


def _one_line_error(proc: subprocess.CompletedProcess[str]) -> str:
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
    assert "Traceback" not in proc.stderr
    return lines[0]


@pytest.fixture
def home(tmp_path: Path) -> Path:
    """A workspace whose skill ``a`` is at version 2 (overwritten once) and ``b`` at 1."""
    home = tmp_path / "home"
    home.mkdir()        # an explicit workspace that does not exist is not found (exit 3)
    assert _cell(home, "skills", "store", "check").returncode == 0
    store = SkillStore(home / "store")
    store.put(Skill("a", "joint_pose", {"q": [1.0]}))
    store.put(Skill("b", "joint_pose", {"q": [5.0]}))
    store.put(Skill("a", "joint_pose", {"q": [2.0]}), 1)
    return home


def test_damaged_shard_check_exit_1_recover_keeps_version_2(home: Path) -> None:
    shard = home / "store" / f"{current_file('skills', 'a')}.json"
    shard.write_bytes(b"\x00" * shard.stat().st_size)
    check = _cell(home, "skills", "store", "check")
    assert check.returncode == 1
    line = _one_line_error(check)
    assert str(shard) in line and "`cell skills store recover`" in line
    show = _cell(home, "skills", "show", "a")
    assert show.returncode == 1 and "store recover" in _one_line_error(show)
    recover = _cell(home, "skills", "store", "recover")
    assert recover.returncode == 0, recover.stderr
    assert "rebuilt 1 damaged file(s) (skills.current/" in recover.stderr
    assert "nothing lost" in recover.stderr
    shown = json.loads(_cell(home, "skills", "show", "a", "--json").stdout)["skill"]
    assert (shown["version"], shown["payload"]) == (2, {"q": [2.0]})
    assert _cell(home, "skills", "store", "check").returncode == 0
    again = _cell(home, "skills", "store", "recover")
    assert again.returncode == 0 and "nothing to recover" in again.stderr


def test_garbage_blob_is_found_reported_lost_and_the_suggestion_works(home: Path) -> None:
    store = SkillStore(home / "store")
    sha = store.table.get("a").blobs["payload"]["sha256"]
    blob = home / "store" / "skills.blobs" / f"{sha}.json"
    blob.write_bytes(b"not the payload")
    check = _cell(home, "skills", "store", "check")
    assert check.returncode == 1
    assert "blob" in _one_line_error(check) and "does not match its hash" in check.stderr
    recover = _cell(home, "skills", "store", "recover")
    assert recover.returncode == 1
    line = _one_line_error(recover)
    assert "'a' version 2" in line and "survives nowhere" in line
    assert "`cell skills history a`" in line
    history = _cell(home, "skills", "history", "a")        # the suggested command works
    assert history.returncode == 0, history.stderr
    restore = _cell(home, "skills", "restore", "a", "1")
    assert restore.returncode == 0, restore.stderr
    # Teaching the same content again repairs the blob of version 2 as well.
    SkillStore(home / "store").put(Skill("a", "joint_pose", {"q": [2.0]}), 3)
    assert _cell(home, "skills", "store", "check").returncode == 0
    old = json.loads(_cell(home, "skills", "show", "a", "--version", "2", "--json").stdout)
    assert old["skill"]["payload"] == {"q": [2.0]}


def test_check_json_lists_every_problem(home: Path) -> None:
    root = home / "store"
    for name in ("a", "b"):
        (root / f"{current_file('skills', name)}.json").write_text("{")
    check = _cell(home, "skills", "store", "check", "--json")
    assert check.returncode == 1
    problems = json.loads(check.stdout)["problems"]
    assert {Path(p["file"]).name for p in problems} == {
        Path(current_file("skills", n)).name + ".json" for n in ("a", "b")}
    err = json.loads(check.stderr)
    assert err["exit_code"] == 1 and "1 more" in err["error"]
    recover = _cell(home, "skills", "store", "recover", "--json")
    assert recover.returncode == 0
    assert len(json.loads(recover.stdout)["repaired"]) == 2
    listed = json.loads(_cell(home, "skills", "ls", "--json").stdout)["skills"]
    assert [(s["name"], s["version"]) for s in listed] == [("a", 2), ("b", 1)]
