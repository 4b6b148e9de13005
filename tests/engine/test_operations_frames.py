"""Component frames (engine.operations.frames) on the fake cell and a real store: calibrated vs
nominal, versioned with history, whichever way the frame was calibrated."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from engine.errors import BadInput, Conflict, NotFound
from engine.fake import FakeCell, default_fake_cell
from engine.operations.frames import (
    CalibratedFrames,
    apply_frame,
    calibrate_by_guidance,
    list_frames,
)
from engine.programs import approach
from engine.programs.moves import pose_distance
from engine.store import SkillStore


@pytest.fixture
def cell() -> FakeCell:
    return default_fake_cell()


@pytest.fixture
def frames(tmp_path: Path) -> CalibratedFrames:
    return CalibratedFrames(SkillStore(tmp_path / "store"),
                            stamp=lambda: ("op@cell", "2026-01-02T03:04:05.000000Z"))


def _guide_near(cell: FakeCell, name: str, dx: float = 0.002) -> np.ndarray:
    """The operator guides the flange next to ``name``'s coupling; returns the coupling."""
    coupling = next(c.coupling for c in cell.components() if c.name == name)
    near = coupling.copy()
    near[:3] += [dx, 0.0, 0.0]
    cell.tool_changer.set_air(True)
    approach(cell, near, 0.08, "guide")
    return coupling


def test_put_find_history_and_the_version_rule(frames: CalibratedFrames) -> None:
    assert frames.find("trolley") is None
    with pytest.raises(NotFound, match="no frame named 'trolley'"):
        frames.get("trolley")
    pose = [0.5, 0.1, 0.2, 2.0 / 2.0002, 0.0, 0.0, 0.0]
    first = frames.put("trolley", pose, expected_version=None)
    assert first.version == 1 and first.method == "teach" and first.written_by == "op@cell"
    assert np.linalg.norm(first.pose[3:]) == pytest.approx(1.0)
    with pytest.raises(Conflict, match="already exists"):
        frames.put("trolley", pose, expected_version=None)
    second = frames.put("trolley", [0.6, 0.1, 0.2, 1, 0, 0, 0], expected_version=1,
                        method="program")
    assert frames.get("trolley").version == 2 and frames.get("trolley").method == "program"
    assert [(h.version, h.pose[0]) for h in frames.history("trolley")] == [(1, 0.5)]
    assert [f.name for f in frames.all()] == ["trolley"] and second.to_dict()["version"] == 2
    with pytest.raises(BadInput, match="unit quaternion"):
        frames.put("x", [0, 0, 0, 2, 0, 0, 0], expected_version=None)
    with pytest.raises(BadInput, match="7 finite numbers"):
        frames.put("x", [0, 0, 0], expected_version=None)


def test_calibration_by_the_program_lands_in_the_store_and_on_the_cell(
        cell: FakeCell, frames: CalibratedFrames) -> None:
    coupling = _guide_near(cell, "trolley")
    report, frame = calibrate_by_guidance(cell, frames, "trolley")
    assert report.ok and report.check("latch pull").value == pytest.approx(0.002)
    assert frame.version == 1 and frame.method == "program"
    assert pose_distance(frame.pose, coupling)[0] < 1e-9
    np.testing.assert_array_equal(cell.frames.get("trolley"), frame.pose)
    assert frames.get("trolley").version == 1
    # listed as calibrated (version, by whom, when, how); the others are nominal
    listing = {e.name: e for e in list_frames(frames, cell.frames)}
    assert set(listing) == set(cell.frames.names())
    entry = listing["trolley"]
    assert entry.calibrated and entry.in_sync and entry.calibration is not None
    assert (entry.calibration.version, entry.calibration.written_by,
            entry.calibration.written_at, entry.calibration.method) == (
        1, "op@cell", "2026-01-02T03:04:05.000000Z", "program")
    nominal = [e for e in listing.values() if not e.calibrated]
    assert len(nominal) == len(listing) - 1 and all(e.in_sync for e in nominal)


def test_a_calibrated_frame_is_not_replaced_without_its_version(
        cell: FakeCell, frames: CalibratedFrames) -> None:
    frames.put("trolley", [0.1, 0.2, 0.3, 1, 0, 0, 0], expected_version=None)
    _guide_near(cell, "trolley")
    q = cell.arm.state().q.copy()
    with pytest.raises(Conflict, match="calibrated already \\(version 1 by op@cell.*"
                                       "expected_version=1"):
        calibrate_by_guidance(cell, frames, "trolley")
    np.testing.assert_array_equal(cell.arm.state().q, q)          # refused before moving
    assert cell.tool_changer.state().attached == ""
    with pytest.raises(Conflict, match="at version 1, not 3 as expected"):
        calibrate_by_guidance(cell, frames, "trolley", expected_version=3)
    _, frame = calibrate_by_guidance(cell, frames, "trolley", expected_version=1)
    assert frame.version == 2 and frames.history("trolley")[0].version == 1
    _guide_near(cell, "trolley")
    _, again = calibrate_by_guidance(cell, frames, "trolley", overwrite=True)
    assert again.version == 3


def test_a_frame_set_on_the_cell_behind_the_store_shows_as_out_of_sync(
        cell: FakeCell, frames: CalibratedFrames) -> None:
    frame = frames.put("trolley", cell.frames.get("trolley"), expected_version=None)
    apply_frame(cell, frame)
    assert next(e for e in list_frames(frames, cell.frames) if e.name == "trolley").in_sync
    moved = frame.pose.copy()
    moved[0] += 0.01
    cell.frames.set("trolley", moved)
    entry = next(e for e in list_frames(frames, cell.frames) if e.name == "trolley")
    assert entry.calibrated and not entry.in_sync
    assert entry.to_dict()["in_sync"] is False
    frames.put("elsewhere", [0, 0, 0, 1, 0, 0, 0], expected_version=None)
    ghost = next(e for e in list_frames(frames, cell.frames) if e.name == "elsewhere")
    np.testing.assert_array_equal(ghost.pose, [0, 0, 0, 1, 0, 0, 0])
