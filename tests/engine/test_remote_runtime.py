"""Issue 16 §5: the cell server's socket lives in a folder private to the user, a folder or
socket of someone else's is refused with one line, and store files follow the user's umask."""

from __future__ import annotations

import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from engine.remote import socket_address
from engine.remote.errors import UnsafePath
from engine.remote.runtime import FOLDER, check_socket_path, runtime_folder

CELL = Path(sys.executable).with_name("cell")
OTHER_UID = 54321
as_root = pytest.mark.skipif(os.getuid() != 0, reason="giving a folder to another user needs "
                                                       "root")


def _mode(path: Path) -> int:
    return stat.S_IMODE(os.lstat(path).st_mode)


def test_the_runtime_folder_is_xdg_runtime_dir_when_it_is_private(tmp_path: Path) -> None:
    xdg = tmp_path / "run"
    xdg.mkdir(mode=0o700)
    os.chmod(xdg, 0o700)
    folder = runtime_folder({"XDG_RUNTIME_DIR": str(xdg)}, temp=str(tmp_path / "tmp"))
    assert folder == xdg / FOLDER and _mode(folder) == 0o700


@pytest.mark.parametrize("problem", ["open to others", "relative", "missing"])
def test_an_unusable_xdg_runtime_dir_falls_back_to_a_private_temporary_folder(
        tmp_path: Path, problem: str) -> None:
    xdg = tmp_path / "run"
    if problem == "open to others":
        xdg.mkdir()
        os.chmod(xdg, 0o755)
    env = {"XDG_RUNTIME_DIR": "run" if problem == "relative" else str(xdg)}
    temp = tmp_path / "tmp"
    temp.mkdir()
    folder = runtime_folder(env, temp=str(temp))
    assert folder == temp / f"{FOLDER}-{os.getuid()}" and _mode(folder) == 0o700


def test_a_folder_of_ones_own_open_to_others_is_closed(tmp_path: Path) -> None:
    folder = tmp_path / f"{FOLDER}-{os.getuid()}"
    folder.mkdir()
    os.chmod(folder, 0o777)
    assert runtime_folder({}, temp=str(tmp_path)) == folder
    assert _mode(folder) == 0o700


@as_root
def test_a_folder_of_another_user_is_refused_in_one_line(tmp_path: Path) -> None:
    folder = tmp_path / f"{FOLDER}-{os.getuid()}"
    folder.mkdir(mode=0o700)
    os.chown(folder, OTHER_UID, OTHER_UID)
    with pytest.raises(UnsafePath) as refused:
        runtime_folder({}, temp=str(tmp_path))
    message = str(refused.value)
    assert f"belongs to uid {OTHER_UID}" in message and "\n" not in message
    assert "XDG_RUNTIME_DIR" in message          # what to do
    assert os.lstat(folder).st_uid == OTHER_UID  # never taken over


def test_a_symbolic_link_in_place_of_the_folder_is_refused(tmp_path: Path) -> None:
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir(mode=0o700)
    (tmp_path / f"{FOLDER}-{os.getuid()}").symlink_to(elsewhere)
    with pytest.raises(UnsafePath, match="a link or a file"):
        runtime_folder({}, temp=str(tmp_path))


@as_root
def test_a_socket_path_that_is_not_ones_own_socket_is_refused(tmp_path: Path) -> None:
    check_socket_path(tmp_path / "none.sock")          # nothing there: fine
    plain = tmp_path / "plain.sock"
    plain.write_text("")
    with pytest.raises(UnsafePath, match="found a file"):
        check_socket_path(plain)
    import socket

    theirs = tmp_path / "theirs.sock"
    with socket.socket(socket.AF_UNIX) as s:
        s.bind(str(theirs))
    os.chown(theirs, OTHER_UID, OTHER_UID)
    with pytest.raises(UnsafePath, match=f"socket of uid {OTHER_UID}"):
        check_socket_path(theirs)
    assert theirs.exists()


def test_the_workspace_socket_is_in_the_private_folder(tmp_path: Path) -> None:
    address = Path(socket_address(tmp_path))
    assert address.parent == runtime_folder()
    assert _mode(address.parent) == 0o700 and len(str(address)) < 100
    assert str(address).startswith(str(runtime_folder()))


@as_root
def test_cell_server_start_refuses_another_users_folder(tmp_path: Path) -> None:
    temp = tmp_path / "tmp"
    temp.mkdir()
    folder = temp / f"{FOLDER}-{os.getuid()}"
    folder.mkdir(mode=0o700)
    os.chown(folder, OTHER_UID, OTHER_UID)
    env = {k: v for k, v in os.environ.items() if k != "XDG_RUNTIME_DIR"}
    env["TMPDIR"] = str(temp)
    done = subprocess.run([str(CELL), "server", "start", "--home", str(tmp_path / "ws")],
                          capture_output=True, text=True, env=env, timeout=120,
                          stdin=subprocess.DEVNULL)
    assert done.returncode == 1, done.stdout + done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and f"belongs to uid {OTHER_UID}" in lines[0], done.stderr
    assert not (tmp_path / "ws" / "cell_server.json").exists()


WRITE = """
import os, sys
from pathlib import Path
from engine.store.files import atomic_write
os.umask(int(sys.argv[2], 8))
path = Path(sys.argv[1])
atomic_write(path, b"{}")
atomic_write(path, b"{}")          # a replacement keeps following the umask
print(oct(os.stat(path).st_mode & 0o777))
"""


@pytest.mark.parametrize(("umask", "mode"), [("022", "0o644"), ("002", "0o664"),
                                             ("077", "0o600")])
def test_store_files_follow_the_umask(tmp_path: Path, umask: str, mode: str) -> None:
    done = subprocess.run([sys.executable, "-c", WRITE, str(tmp_path / "t.json"), umask],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == mode
    assert not list(tmp_path.glob(".tmp-*"))
