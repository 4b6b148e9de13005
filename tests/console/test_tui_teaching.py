"""The Teach screen's glue without the UI: the cell driver's snapshots and recordings become
captures that the engine's teaching pipeline saves as every kind (joint pose, Cartesian pose,
AL-DMP, DMP, Cartesian DMP, PTP, family), with the keyboard's standstills cut out."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from console.tui.cell_driver import Recording, snapshot_from_cell
from console.tui.teaching import capture_from_recording, capture_from_snapshot
from engine.errors import BadInput
from engine.fake import default_fake_cell
from engine.operations import teach
from engine.ports import Cell
from engine.store import SkillStore
from skills.arclength import find_pauses


def _recording(with_pause: bool) -> Recording:
    rec = Recording()
    t = np.arange(0.0, 2.0, 0.04)
    s = np.clip(t / 1.6, 0, 1) if not with_pause else np.where(t < 0.6, t / 1.2, np.where(
        t < 1.0, 0.5, 0.5 + (t - 1.0) / 1.6))
    s = np.minimum(s, 1.0)
    for ti, si in zip(t, s, strict=True):
        q = np.array([si, 0.5 * si, 0, -2.0, 0, 1.5, 0.7])
        rec.add(float(ti), q, np.array([0.5 + 0.1 * si, 0, 0.5, 0, 1, 0, 0]))
    return rec


def test_captures_carry_what_the_driver_saw() -> None:
    cell: Cell = default_fake_cell()
    snap = snapshot_from_cell(cell)
    mark = capture_from_snapshot(snap, source="wrist", user="op")
    assert mark.type == "mark" and mark.source == "wrist" and mark.user == "op"
    np.testing.assert_array_equal(mark.q, snap.q)
    assert mark.cell_state == snap.cell_state() and teach.kinds_for(mark) == teach.MARK_KINDS
    rec = capture_from_recording(_recording(True), snap, source="keyboard", user="op")
    assert rec.type == "recording" and rec.t is not None and rec.t[0] == 0.0
    assert rec.y is not None and rec.poses is not None and rec.y.shape == (50, 7)
    assert rec.summary() == "rec 2.0 s 50 smp" and rec.id > mark.id
    with pytest.raises(BadInput, match="too short"):
        capture_from_recording(Recording(), snap, source="keyboard", user="op")


def test_every_kind_saves_from_the_buffer_with_standstills_cut(tmp_path: Path) -> None:
    store = SkillStore(tmp_path / "store")
    cell: Cell = default_fake_cell()
    snap = snapshot_from_cell(cell)
    mark = capture_from_snapshot(snap, source="keyboard", user="t")
    for kind in teach.MARK_KINDS:
        teach.commit(store, teach.prepare_capture(store, kind, kind, mark), None)
    assert store.get("joint_pose").payload["q"] == mark.q.tolist()
    rec = capture_from_recording(_recording(True), snap, source="keyboard", user="t")
    assert rec.t is not None and rec.y is not None and find_pauses(rec.t, rec.y)
    others = [capture_from_recording(_recording(False), snap, source="keyboard", user="t")
              for _ in range(2)]
    for kind in teach.RECORDING_KINDS:
        prepared = teach.prepare_capture(store, kind, kind, rec, members=[rec, *others])
        if kind != "family":                      # the pause and the final rest
            assert prepared.standstill_seconds == pytest.approx(0.4 + 0.16, abs=0.05)
        else:                                     # and the final rests of the other two
            assert prepared.standstill_seconds == pytest.approx(0.56 + 2 * 0.36, abs=0.1)
        teach.commit(store, prepared, None)
    assert store.names() == sorted([*teach.MARK_KINDS, *teach.RECORDING_KINDS])
    demo = store.demonstration("aldmp")
    assert demo is not None and demo["space"] == "joint" and len(demo["t"]) < 50
    assert store.demonstration("family") is None
