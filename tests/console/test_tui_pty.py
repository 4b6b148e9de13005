"""The real ``cell`` command in a pseudo-terminal: it opens the console on the Teach screen,
a key press marks, ctrl+s saves under a typed name, ctrl+q quits."""

from __future__ import annotations

import os
import re
import shutil
import sys
from pathlib import Path

import pexpect
import pytest

from engine.store import SkillStore

ANSI = re.compile(r"\x1b\[[0-9;?]*[A-Za-z]|\x1b[()][A-Za-z0-9]|\x1b[>=]")


def _cell() -> str:
    exe = Path(sys.executable).with_name("cell")
    found = str(exe) if exe.exists() else shutil.which("cell")
    if found is None:
        pytest.skip("the cell script is not installed")
    return found


def test_cell_without_arguments_opens_the_console(tmp_path: Path) -> None:
    env = {**os.environ, "CELL_HOME": str(tmp_path / "ws"), "CELL_CONSOLE_CELL": "fake",
           "TERM": "xterm-256color", "TEXTUAL_ANIMATIONS": "none", "COLUMNS": "80",
           "LINES": "24"}
    env.pop("TEXTUAL", None)
    child = pexpect.spawn(_cell(), [], env=env, dimensions=(24, 80), encoding="utf-8",
                          timeout=20)
    try:
        child.expect("Sw1")                      # the footer of the Teach screen
        child.expect("Captures")
        child.expect("in control")              # the control lease was granted
        child.send("a")
        child.expect("mark")                     # a row in the capture buffer
        child.send("\x13")                       # ctrl+s
        child.expect("Save capture")
        child.send("pty_home")
        child.send("\r")
        child.expect("saved")
        child.send("\x11")                       # ctrl+q
        child.expect(pexpect.EOF)
    finally:
        child.close(force=True)
    store = SkillStore(tmp_path / "ws" / "store")
    assert store.names() == ["pty_home"]
    assert store.get("pty_home").kind == "joint_pose"


def test_cell_without_a_terminal_refuses(tmp_path: Path) -> None:
    import subprocess

    done = subprocess.run([_cell()], env={**os.environ, "CELL_HOME": str(tmp_path)},
                          stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=30)
    assert done.returncode != 0
    assert "needs a terminal" in done.stderr
