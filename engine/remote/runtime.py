"""Where the cell server's socket lives: a folder private to the user (issue 16, part 5).

A socket in the shared temporary folder at a predictable name lets another local user take the
name first (a folder or a socket of theirs there stops the server from starting) or watch who
connects. The socket therefore lives in a folder only its user can enter:

1. ``$XDG_RUNTIME_DIR/adaptive-cell`` when ``$XDG_RUNTIME_DIR`` is set, is a folder (not a
   symbolic link) owned by the user and closed to everyone else (mode ``0700``), as the
   session manager makes it;
2. else ``<temporary folder>/adaptive-cell-<uid>``, which the project creates with mode
   ``0700``.

A folder (or a socket in it) that exists but belongs to someone else, or is a symbolic link,
is refused with :class:`~engine.remote.errors.UnsafePath`, never used; a folder of the user's
own that others may enter is closed (``chmod 0700``).
"""

from __future__ import annotations

import os
import stat
import tempfile
from collections.abc import Mapping
from pathlib import Path

from .errors import UnsafePath

#: Name of the project's folder inside the runtime folder.
FOLDER = "adaptive-cell"
#: Permission bits of everyone but the owner.
_OTHERS = stat.S_IRWXG | stat.S_IRWXO


def _uid() -> int:
    return os.getuid() if hasattr(os, "getuid") else 0


def _private_xdg(environ: Mapping[str, str]) -> Path | None:
    """``$XDG_RUNTIME_DIR`` when it is a real folder of the user's, closed to others."""
    raw = environ.get("XDG_RUNTIME_DIR", "")
    if not raw or not os.path.isabs(raw):
        return None
    try:
        st = os.lstat(raw)
    except OSError:
        return None
    if not stat.S_ISDIR(st.st_mode) or st.st_uid != _uid() or st.st_mode & _OTHERS:
        return None
    return Path(raw)


def check_private_folder(folder: Path) -> Path:
    """Make ``folder`` (mode ``0700``) or check it is the user's own real folder; returns it.

    Raises
    ------
    UnsafePath
        It is a symbolic link, not a folder, or belongs to another user.
    """
    try:
        os.mkdir(folder, 0o700)
    except FileExistsError:
        pass
    except OSError as exc:
        raise UnsafePath(f"cannot make the cell server's private folder {folder} ({exc}); "
                         "set $XDG_RUNTIME_DIR to a folder of yours with mode 0700") from None
    st = os.lstat(folder)
    if stat.S_ISLNK(st.st_mode) or not stat.S_ISDIR(st.st_mode):
        raise UnsafePath(f"expected the cell server's private folder {folder} to be a folder, "
                         "found a link or a file: someone else may have put it there; remove "
                         "it or set $XDG_RUNTIME_DIR to a folder of yours with mode 0700")
    if st.st_uid != _uid():
        raise UnsafePath(f"expected the cell server's private folder {folder} to be yours (uid "
                         f"{_uid()}), it belongs to uid {st.st_uid}: refusing to use it; remove "
                         "it or set $XDG_RUNTIME_DIR to a folder of yours with mode 0700")
    if st.st_mode & _OTHERS:
        os.chmod(folder, 0o700)
    return folder


def runtime_folder(environ: Mapping[str, str] | None = None, temp: str | None = None) -> Path:
    """The user's private folder of cell server sockets (made when missing; module docstring).

    Parameters
    ----------
    environ : mapping, optional
        The environment (default ``os.environ``).
    temp : str, optional
        The temporary folder (default :func:`tempfile.gettempdir`).
    """
    env = os.environ if environ is None else environ
    xdg = _private_xdg(env)
    if xdg is not None:
        return check_private_folder(xdg / FOLDER)
    base = Path(temp if temp is not None else tempfile.gettempdir())
    return check_private_folder(base / f"{FOLDER}-{_uid()}")


def check_socket_path(path: Path) -> None:
    """Refuse a socket path that exists and is not the user's own socket (a server may remove
    and rebind only its own stale socket)."""
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return
    if not stat.S_ISSOCK(st.st_mode) or st.st_uid != _uid():
        raise UnsafePath(f"expected {path} to be a socket of yours (uid {_uid()}) or nothing, "
                         f"found a {'socket' if stat.S_ISSOCK(st.st_mode) else 'file'} of uid "
                         f"{st.st_uid}: refusing to replace it; remove it and start again")
