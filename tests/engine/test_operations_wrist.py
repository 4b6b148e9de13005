"""The wrist vocabulary and the press journal (engine.operations.wrist) on the fake cell and a
real store."""

from __future__ import annotations

from pathlib import Path

from engine.events import WristEvent, WristInput
from engine.fake import default_fake_cell
from engine.operations import wrist
from engine.ports import Cell
from engine.store import SkillStore


def _event(cell: Cell, which: WristInput) -> WristEvent:
    return WristEvent(cell.clock.now(), which, wrist.wrist_value(cell, which), "wrist", "")


def test_switches_follow_the_devices_and_refusals_are_reported() -> None:
    cell: Cell = default_fake_cell()
    out = wrist.apply_wrist(cell, _event(cell, "switch1"))
    assert out.ok and out.message == "gravity compensation on"
    assert cell.arm.state().gravity_compensation and cell.wrist.leds()["switch1"]
    air = cell.tool_changer.state().air
    assert wrist.apply_wrist(cell, _event(cell, "button_b")).ok
    assert cell.tool_changer.state().air is not air
    assert cell.wrist.leds()["button_b"] is cell.tool_changer.state().air
    if not cell.tool_changer.state().air:             # without air the changer refuses
        out = wrist.apply_wrist(cell, _event(cell, "switch2"))
        assert not out.ok and out.message.startswith("refused: ")
        assert not cell.wrist.leds()["switch2"]
    assert wrist.apply_wrist(cell, _event(cell, "button_a")).mark


def test_a_key_press_toggles_and_a_mark_needs_no_device() -> None:
    cell: Cell = default_fake_cell()
    out = wrist.press(cell, "switch1", source="keyboard", user="op")
    assert out.ok and out.event.value is True and out.event.source == "keyboard"
    assert out.event.user == "op" and out.event.time == cell.clock.now()
    assert not wrist.press(cell, "switch1", source="keyboard", user="op").event.value
    assert not cell.arm.state().gravity_compensation
    mark = wrist.marked(3.5, source="keyboard", user="op")
    assert mark.mark and mark.ok and mark.event.input == "button_a" and mark.event.time == 3.5
    assert wrist.WRIST_NAMES["button_a"] == "button A" and len(wrist.WRIST_NAMES) == 4


def test_presses_are_journalled_per_day(tmp_path: Path) -> None:
    store = SkillStore(tmp_path / "store")
    cell: Cell = default_fake_cell()
    batch = [wrist.press(cell, "switch1", source="keyboard", user="op"),
             wrist.marked(1.0, source="wrist", user="")]
    assert wrist.journal_presses(store, batch, day=lambda: "20260102") == 2
    assert wrist.journal_presses(store, [], day=lambda: "20260102") == 0
    rows = wrist.read_presses(store, "20260102")
    assert [r["input"] for r in rows] == ["switch1", "button_a"]
    assert [r["source"] for r in rows] == ["keyboard", "wrist"]
    assert rows[0]["ok"] and rows[0]["message"] == "gravity compensation on"
    assert rows[0]["console"] and rows[0]["at"]
    assert wrist.read_presses(store, "20260103") == []
    assert (store.path / "console" / "presses-20260102.json").is_file()
