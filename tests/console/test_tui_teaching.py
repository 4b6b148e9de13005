"""The teaching logic without the UI: wrist inputs on the fake cell, pause removal, saving
captures as each kind (joint pose, Cartesian pose, AL-DMP, DMP, family)."""

from __future__ import annotations

import numpy as np
import pytest

from console.tui.cell_driver import Recording, snapshot_from_cell
from console.tui.teaching import (
    apply_wrist,
    capture_from_recording,
    capture_from_snapshot,
    remove_pauses,
    skill_from_capture,
    wrist_value,
)
from engine.errors import BadInput
from engine.events import WristEvent, WristInput
from engine.fake import default_fake_cell
from engine.ports import Cell
from skills.arclength import find_pauses


def _event(cell: Cell, which: WristInput) -> WristEvent:
    return WristEvent(cell.clock.now(), which, wrist_value(cell, which), "keyboard", "t")


def test_switches_follow_the_devices_and_refusals_are_reported() -> None:
    cell: Cell = default_fake_cell()
    out = apply_wrist(cell, _event(cell, "switch1"))
    assert out.ok and cell.arm.state().gravity_compensation and cell.wrist.leds()["switch1"]
    air = cell.tool_changer.state().air
    assert apply_wrist(cell, _event(cell, "button_b")).ok
    assert cell.tool_changer.state().air is not air
    # without air the tool changer refuses to change state: reported, LED stays off
    if not cell.tool_changer.state().air:
        out = apply_wrist(cell, _event(cell, "switch2"))
        assert not out.ok and "refused" in out.message
        assert not cell.wrist.leds()["switch2"]
    assert apply_wrist(cell, _event(cell, "button_a")).mark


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


def test_remove_pauses_makes_a_regular_curve() -> None:
    rec = _recording(with_pause=True)
    t, y = np.asarray(rec.t), np.vstack(rec.q)
    assert find_pauses(t, y)
    t2, y2, removed = remove_pauses(t, y)
    assert removed == pytest.approx(0.4 + 0.16, abs=0.05)      # the pause and the final rest
    assert not find_pauses(t2, y2)
    assert np.all(np.diff(t2) > 0) and np.allclose(y2[-1], y[-1])


def test_every_kind_saves() -> None:
    cell: Cell = default_fake_cell()
    snap = snapshot_from_cell(cell)
    mark = capture_from_snapshot(snap, source="keyboard", user="t")
    assert skill_from_capture(mark, "m", "joint_pose").payload["q"] == mark.q.tolist()
    pose = skill_from_capture(mark, "p", "cartesian_pose").payload["pose"]
    assert np.isclose(np.linalg.norm(pose[3:]), 1.0)
    with pytest.raises(BadInput):
        skill_from_capture(mark, "x", "aldmp")
    rec = capture_from_recording(_recording(True), snap, source="keyboard", user="t")
    assert skill_from_capture(rec, "a", "aldmp").kind == "aldmp"
    assert skill_from_capture(rec, "d", "dmp").kind == "dmp"
    with pytest.raises(BadInput, match="at least 2 recordings"):
        skill_from_capture(rec, "f", "family", family_members=[rec])
    other = capture_from_recording(_recording(False), snap, source="keyboard", user="t")
    third = capture_from_recording(_recording(False), snap, source="keyboard", user="t")
    fam = skill_from_capture(rec, "f", "family", family_members=[rec, other, third])
    assert fam.kind == "family"
    with pytest.raises(BadInput, match="too short"):
        capture_from_recording(Recording(), snap, source="keyboard", user="t")
