"""Captures kept in the workspace until they are saved or discarded.

A capture (a mark or a recording of the console's teach buffer,
:class:`engine.demonstration.Capture`) lives only in the console's memory until it is saved as
a skill. So that an SSH drop, a killed console or a restart loses none, every capture is also
kept as one file ``<workspace>/captures/<key>.json``, written atomically (and synced) when it is
taken and removed when it is saved or discarded. A console that starts offers the kept ones
back (:meth:`KeptCaptures.load`, oldest first).

One file per capture: two consoles on one workspace never overwrite each other's captures, and
saving or discarding one removes only its file. A file that does not parse (a disk that filled
up mid-write cannot leave one: the write is atomic) is set aside as ``<key>.json.bad`` with a
warning, never loaded again and never deleted; the temporary file of a write that was killed
half-way is removed (the capture it held was not kept yet).
"""

from __future__ import annotations

import json
import logging
import os
import time
import uuid
from contextlib import suppress
from pathlib import Path
from typing import Any

import numpy as np

from ..demonstration import Capture
from ..errors import BadInput
from ..store.files import TMP_PREFIX, atomic_write
from ..workspace import Workspace

log = logging.getLogger(__name__)

#: Folder of the kept captures, inside the workspace.
CAPTURE_FOLDER = "captures"
#: Version of the file format.
FORMAT = 1
_ARRAYS = ("q", "tool_pose", "t", "y", "poses")
#: Age [s] after which a temporary file of a capture being written is a killed write's.
STALE_TEMPORARY = 60.0


def dict_from_capture(capture: Capture) -> dict[str, Any]:
    """Plain JSON form of a capture (arrays as nested lists, absent ones as None)."""
    out: dict[str, Any] = {"format": FORMAT, "id": capture.id, "type": capture.type,
                           "taken_at": capture.taken_at, "cell_time": capture.cell_time,
                           "tool": capture.tool, "cell_state": capture.cell_state,
                           "source": capture.source, "user": capture.user}
    for name in _ARRAYS:
        value = getattr(capture, name)
        out[name] = None if value is None else np.asarray(value, dtype=float).tolist()
    return out


def capture_from_dict(d: dict[str, Any], source: str = "a kept capture") -> Capture:
    """Inverse of :func:`dict_from_capture`.

    Raises
    ------
    BadInput
        A field is missing or of the wrong form (``source`` names the file).
    """
    try:
        if d.get("format") != FORMAT:
            raise ValueError(f"format {d.get('format')!r}, expected {FORMAT}")
        if d["type"] not in ("mark", "recording"):
            raise ValueError(f"type {d['type']!r}")
        arrays = {name: None if d.get(name) is None else np.asarray(d[name], dtype=float)
                  for name in _ARRAYS}
        q, pose = arrays["q"], arrays["tool_pose"]
        if q is None or pose is None or pose.shape != (7,):
            raise ValueError("q and a tool_pose of 7 numbers are needed")
        return Capture(id=int(d["id"]), type=d["type"], taken_at=str(d["taken_at"]),
                       cell_time=float(d["cell_time"]), tool=str(d["tool"]), q=q,
                       tool_pose=pose, cell_state=dict(d.get("cell_state") or {}),
                       source=str(d.get("source", "keyboard")), user=str(d.get("user", "")),
                       t=arrays["t"], y=arrays["y"], poses=arrays["poses"])
    except (KeyError, TypeError, ValueError) as exc:
        raise BadInput(f"{source}: expected a capture as the console keeps it, got "
                       f"{type(exc).__name__}: {str(exc)[:80]}") from None


class KeptCaptures:
    """The captures kept in one workspace (see the module docstring).

    Parameters
    ----------
    workspace : Workspace
    """

    def __init__(self, workspace: Workspace) -> None:
        self.folder = workspace.root / CAPTURE_FOLDER

    @staticmethod
    def new_key(capture: Capture) -> str:
        """A key no other capture has (its time, then random)."""
        return f"{capture.taken_at.replace(':', '').replace('-', '')}-{uuid.uuid4().hex[:8]}"

    def keep(self, capture: Capture, key: str | None = None) -> str:
        """Write ``capture`` to its own file (atomically, synced) as ``key`` (default: a
        :meth:`new_key`); returns the key."""
        key = key or self.new_key(capture)
        self.folder.mkdir(parents=True, exist_ok=True)
        atomic_write(self._path(key), json.dumps(dict_from_capture(capture)).encode(),
                     backup=False)
        return key

    def drop(self, key: str) -> None:
        """Forget the capture kept as ``key`` (saved or discarded; gone already is fine)."""
        with suppress(FileNotFoundError):
            os.unlink(self._path(key))

    def load(self) -> list[tuple[str, Capture]]:
        """Every kept capture with its key, oldest first; a file that does not parse is set
        aside (``.bad``) with a warning."""
        if not self.folder.is_dir():
            return []
        self._remove_stale_temporaries()
        out: list[tuple[str, Capture]] = []
        for path in sorted(self.folder.glob("*.json")):
            if path.name.startswith((".", TMP_PREFIX)):
                continue
            try:
                capture = capture_from_dict(json.loads(path.read_bytes()), str(path))
            except (BadInput, ValueError, OSError) as exc:
                log.warning("kept capture %s does not read (%s); set aside as %s.bad",
                            path, str(exc)[:120], path.name)
                with suppress(OSError):
                    path.replace(path.with_name(path.name + ".bad"))
                continue
            out.append((path.stem, capture))
        out.sort(key=lambda kc: kc[1].taken_at)
        return out

    def _remove_stale_temporaries(self) -> None:
        """Remove the temporary files of writes killed half-way (older than
        :data:`STALE_TEMPORARY` s: another console may be writing one now)."""
        now = time.time()
        for path in self.folder.glob(f"{TMP_PREFIX}*"):
            with suppress(OSError):
                if now - path.stat().st_mtime > STALE_TEMPORARY:
                    path.unlink()

    def _path(self, key: str) -> Path:
        if not key or "/" in key or key.startswith("."):
            raise BadInput(f"expected the key of a kept capture, got {key[:40]!r}")
        return self.folder / f"{key}.json"
