"""SVG snapshots of the five screens at 80x24 (written into tmp_path; asserted on their text,
not compared pixel by pixel, so a Textual upgrade does not break them for style alone)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
from _screen_text import screen_text
from _tui_helpers import fake_app, ready, run, settle, until

from engine.store import Skill
from skills import ALDMP

EXPECT = {
    "f1": ["Robot", "Wrist", "Captures", "Presses", "guide joint", "Grav", "a Mark", "^s"],
    "f2": ["Skills", "approach", "aldmp", "History", "Rename"],
    "f3": ["Behaviours", "State machine", "Journal", "Pause", "Force"],
    "f4": ["Jobs", "progress", "objective", "Submit", "Cancel"],
    "f5": ["Devices", "rail", "H1", "Safe stop"],
}


def _svg_text(svg: str) -> str:
    return re.sub(r"&#160;|&nbsp;", " ", " ".join(re.findall(r">([^<>]+)</text>", svg)))


def test_every_screen_renders_at_80x24(tmp_path: Path) -> None:
    app = fake_app(tmp_path)
    t = np.linspace(0.0, 1.0, 51)
    app.ctx.store.put(Skill.from_object("approach", ALDMP.fit(t, np.c_[t, t ** 2], 8, 8)))

    async def go() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            await ready(pilot)
            for key, words in EXPECT.items():
                await pilot.press(key)
                await pilot.pause(0.3)
                await settle(pilot)
                if key == "f2":
                    await until(pilot, lambda: "approach" in screen_text(app))
                path = Path(app.save_screenshot(f"{key}.svg", path=str(tmp_path)))
                svg = path.read_text(encoding="utf-8")
                assert svg.startswith("<svg")
                text = screen_text(app)
                lines = text.splitlines()
                assert len(lines) == 24 and max(len(s) for s in lines) <= 80
                for word in words:
                    assert word.lower() in text.lower(), (key, word, text)
                flat = _svg_text(svg).lower()
                assert words[0].lower() in flat

    run(go())
