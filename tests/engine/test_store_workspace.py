"""Workspace resolution (--home > $CELL_HOME > user data dir) and provenance basics."""

from __future__ import annotations

from pathlib import Path

import pytest

from engine.errors import BadInput
from engine.provenance import Provenance, write_stamp
from engine.workspace import default_home, open_workspace, resolve_home


def test_resolution_order(tmp_path: Path) -> None:
    env = {"CELL_HOME": str(tmp_path / "env"), "HOME": str(tmp_path)}
    assert resolve_home(tmp_path / "flag", env) == tmp_path / "flag"
    assert resolve_home(None, env) == tmp_path / "env"
    assert resolve_home("", env) == tmp_path / "env"
    assert resolve_home(None, {"XDG_DATA_HOME": str(tmp_path / "xdg")}) == \
        tmp_path / "xdg" / "adaptive-cell"
    assert default_home({}).parts[-3:] == (".local", "share", "adaptive-cell")


def test_created_on_first_use(tmp_path: Path) -> None:
    ws = open_workspace(tmp_path / "a" / "b", {})
    assert ws.root.is_dir() and ws.store_dir == ws.root / "store"
    assert ws.behaviours_dir == ws.root / "behaviours"
    (tmp_path / "file").write_text("")
    with pytest.raises(BadInput, match="not a folder"):
        open_workspace(tmp_path / "file", {})


def test_provenance_round_trip_and_stamp() -> None:
    p = Provenance.now("learned", robot="ur5e", cell_state={"tool": "screwdriver"},
                       origin={"family": "f", "version": 2}, clock=lambda: "2026-01-01T00:00:00Z")
    assert Provenance.from_dict(p.to_dict()) == p
    assert p.time == "2026-01-01T00:00:00Z"
    who, when = write_stamp(lambda: "t")
    assert "@" in who and when == "t"
