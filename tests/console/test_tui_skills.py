"""Pilot tests of the Skills screen: table, details with a plot, history and restore, delete to
the trash and undelete, rename; deleting or renaming a skill that behaviours use is refused
(the engine's where-used rule) and the refusal offers to do it anyway."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from _tui_helpers import fake_app, run, settle, until

from console.tui.screens.dialogs import ConfirmDialog, InUseDialog, PromptDialog
from console.tui.screens.history_dialog import HistoryDialog
from console.tui.screens.skills import SkillsScreen
from console.tui.widgets.skill_table import SkillTable
from engine.store import Skill, SkillStore
from skills import ALDMP


def _seed(store: SkillStore) -> None:
    t = np.linspace(0.0, 2.0, 101)
    y = np.stack([np.sin(t), np.cos(t), t], axis=1)
    store.put(Skill.from_object("approach", ALDMP.fit(t, y, 10, 10)))
    store.put(Skill("home", "joint_pose", {"q": [0.0] * 7}))
    store.put(Skill("home", "joint_pose", {"q": [0.1] * 7}), expected_version=1)


def _text(app: object) -> str:
    return " ".join(str(w.render()) for w in app.screen.query("Label"))  # type: ignore[attr-defined]


def _table(app: object) -> SkillTable:
    return app.screen.query_one(SkillTable)  # type: ignore[attr-defined]


def test_table_details_history_restore(tmp_path: Path) -> None:
    app = fake_app(tmp_path, cell_factory=None)
    _seed(app.ctx.store)

    async def go() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            await until(pilot, lambda: app.control_known, what="control")
            await pilot.press("f2")
            await until(pilot, lambda: isinstance(app.screen, SkillsScreen)
                        and _table(app).row_count == 2, what="the skill table")
            await settle(pilot)
            assert set(_table(app).infos) == {"approach", "home"}
            assert _table(app).selected_name() == "approach"
            assert app.screen.plot_speed is False
            await pilot.press("p")                       # the AL-DMP speed profile
            await settle(pilot)
            assert app.screen.plot_speed is True
            await pilot.press("down", "h")               # history of home
            await until(pilot, lambda: isinstance(app.screen, HistoryDialog))
            await pilot.press("down", "enter")           # pick version 1
            await settle(pilot)
            store = app.ctx.store
            assert store.get("home").version == 3
            assert store.get("home").payload["q"] == [0.0] * 7
            assert store.info("home").restored_from == 1

    run(go())


def test_delete_undelete_and_rename_with_where_used(tmp_path: Path) -> None:
    app = fake_app(tmp_path, cell_factory=None)
    _seed(app.ctx.store)
    beh = app.ctx.workspace.behaviours_dir
    beh.mkdir(parents=True)
    (beh / "uses_home.yaml").write_text("states:\n  go:\n    args: {skill: home}\n")

    async def go() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            await until(pilot, lambda: app.control_known, what="control")
            store = app.ctx.store
            await pilot.press("f2")
            await until(pilot, lambda: isinstance(app.screen, SkillsScreen)
                        and _table(app).row_count == 2)
            await settle(pilot)
            await pilot.press("d")                        # delete approach
            await until(pilot, lambda: isinstance(app.screen, ConfirmDialog))
            await pilot.press("y")
            await settle(pilot)
            assert store.names() == ["home"]
            await pilot.press("u")
            await until(pilot, lambda: isinstance(app.screen, PromptDialog))
            await pilot.press("enter")                    # default: the last deleted
            await settle(pilot)
            assert store.names() == ["approach", "home"]
            await until(pilot, lambda: _table(app).row_count == 2)
            await pilot.press("down", "n")                # rename home (used by a behaviour)
            await until(pilot, lambda: isinstance(app.screen, PromptDialog))
            await pilot.press(*["backspace"] * 4, *"park", "enter")
            await until(pilot, lambda: isinstance(app.screen, InUseDialog),
                        what="the where-used refusal")
            text = _text(app)
            assert "skill 'home' is used by 1 behaviour reference: uses_home.yaml:3" in text
            assert "y rename anyway" in text
            await pilot.press("n")                        # keep it
            await settle(pilot)
            assert store.names() == ["approach", "home"]
            await pilot.press("n")
            await until(pilot, lambda: isinstance(app.screen, PromptDialog))
            await pilot.press(*["backspace"] * 4, *"park", "enter")
            await until(pilot, lambda: isinstance(app.screen, InUseDialog))
            await pilot.press("y")                        # rename anyway
            await settle(pilot)
            assert store.names() == ["approach", "park"]

    run(go())


def test_deleting_a_used_skill_is_refused_unless_done_anyway(tmp_path: Path) -> None:
    app = fake_app(tmp_path, cell_factory=None)
    _seed(app.ctx.store)
    beh = app.ctx.workspace.behaviours_dir
    beh.mkdir(parents=True)
    (beh / "uses_home.yaml").write_text("states:\n  go:\n    args: {skill: home}\n")

    async def go() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            await until(pilot, lambda: app.control_known, what="control")
            store = app.ctx.store
            await pilot.press("f2")
            await until(pilot, lambda: isinstance(app.screen, SkillsScreen)
                        and _table(app).row_count == 2)
            await settle(pilot)
            await pilot.press("down", "d")                # delete home (used)
            await until(pilot, lambda: isinstance(app.screen, InUseDialog),
                        what="the where-used refusal")
            text = _text(app)
            assert "skill 'home' is used by 1 behaviour reference: uses_home.yaml:3" in text
            assert "y delete anyway" in text and "will not run" in text
            await pilot.press("n")
            await settle(pilot)
            assert store.names() == ["approach", "home"]   # refused: nothing deleted
            await pilot.press("d")
            await until(pilot, lambda: isinstance(app.screen, InUseDialog))
            await pilot.press("y")                        # delete anyway
            await settle(pilot)
            assert store.names() == ["approach"]
            assert [t.name for t in store.trash()] == ["home"]

    run(go())
