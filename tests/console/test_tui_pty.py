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
        child.expect("Grav")                     # the footer of the Teach screen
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


def test_cell_opens_the_console_on_the_simulated_cell_of_a_new_workspace(tmp_path: Path) -> None:
    """What `make run` does on a fresh machine: `cell` builds the default workspace and starts
    the cell server (the simulation runs there, not in the console), then quits leaving the
    server running for the next console or run."""
    import time

    from console.cell_server import stop_server
    from engine.remote import connect

    home = tmp_path / "ws"
    env = {**os.environ, "CELL_HOME": str(home), "TERM": "xterm-256color",
           "TEXTUAL_ANIMATIONS": "none", "COLUMNS": "80", "LINES": "24"}
    env.pop("CELL_CONSOLE_CELL", None)
    env.pop("TEXTUAL", None)
    child = pexpect.spawn(_cell(), [], env=env, dimensions=(24, 80), encoding="utf-8",
                          timeout=30)
    try:
        child.expect("Grav")
        child.expect("simulated cell")             # the title names the cell
        deadline = time.monotonic() + 150
        remote = connect(home)
        while remote is None and time.monotonic() < deadline:
            time.sleep(0.2)
            remote = connect(home)
        assert remote is not None, "the console did not start the cell server"
        remote.close()
        child.expect("in control")
        time.sleep(1.0)                            # the first snapshot reaches the console
        child.send("a")
        child.expect("mark", timeout=30)           # marking needs the live cell state
        child.send("\x11")
        child.expect(pexpect.EOF)
        assert (home / "cell.yaml").is_file() and (home / "behaviours").is_dir()
        assert connect(home) is not None           # the server outlives the console
    finally:
        child.close(force=True)
        stop_server(home)
