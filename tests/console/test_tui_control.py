"""One console controls the cell, others watch and can take control with a confirmation; a
dropped controller's lease lapses. The command palette reaches the screens' actions."""

from __future__ import annotations

from pathlib import Path

from _tui_helpers import fake_app, ready, run, settle, until

from console.tui.lease import ControlLease
from console.tui.screens.dialogs import ConfirmDialog
from console.tui.widgets.capture_buffer import CaptureBuffer
from engine.store import Database


def test_lease_lapses_without_heartbeat(tmp_path: Path) -> None:
    now = [1000.0]
    db = Database(tmp_path / "store")
    a = ControlLease(db, ttl=10.0, clock=lambda: now[0], user="anna")
    b = ControlLease(db, ttl=10.0, clock=lambda: now[0], user="bob")
    assert a.acquire() is None and a.held()
    other = b.acquire()
    assert other is not None and other.user == "anna"
    now[0] += 5.0
    assert a.heartbeat()
    now[0] += 8.0                       # 8 s after the last heartbeat: still anna's
    assert b.acquire() is not None
    now[0] += 3.0                       # 11 s: lapsed (anna's SSH connection dropped)
    assert b.holder() is None
    assert b.acquire() is None and b.held()
    assert not a.heartbeat()            # anna learns she lost control
    assert b.acquire(take=False) is None
    a.acquire(take=True)                # taking a live lease is explicit
    assert a.held() and not b.held()


def test_second_console_watches_and_takes_control(tmp_path: Path) -> None:
    first = fake_app(tmp_path, user="anna")
    second = fake_app(tmp_path, user="bob")
    second.ctx.store = first.ctx.store

    async def go() -> None:
        async with first.run_test(size=(80, 24)) as p1:
            await ready(p1)
            await until(p1, lambda: first.lease.held(), what="first in control")
            async with second.run_test(size=(80, 24)) as p2:
                second.lease.db = first.ctx.store.db
                second.acquire_control()
                await ready(p2)
                await until(p2, lambda: not second.in_control, what="second watching")
                assert "anna" in second.sub_title
                await p2.press("a")                   # refused: watching only
                await settle(p2)
                assert second.screen.query_one(CaptureBuffer).row_count == 0
                await p2.press("ctrl+t")
                await until(p2, lambda: isinstance(second.screen, ConfirmDialog))
                await p2.press("y")
                await until(p2, lambda: second.in_control, what="second took control")
                first.renew_control()
                await until(p1, lambda: not first.in_control, what="first watching")
                await p2.press("a")
                await until(p2, lambda: second.screen.query_one(CaptureBuffer).row_count == 1)

    run(go())


def test_command_palette_reaches_screen_actions(tmp_path: Path) -> None:
    app = fake_app(tmp_path)

    async def go() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            await ready(pilot)
            titles = [c.title for c in app.get_system_commands(app.screen)]
            for expected in ("Go to Skills", "Go to Jobs", "Teach: Mark", "Teach: Rec",
                             "Teach: Calibrate", "Take control"):
                assert expected in titles
            await pilot.press("ctrl+p")
            await pilot.pause(0.2)
            await pilot.press(*"Go to Jobs")
            await pilot.pause(0.3)
            await pilot.press("enter")
            await until(pilot, lambda: type(app.screen).__name__ == "JobsScreen",
                        what="the Jobs screen from the palette")

    run(go())


def test_a_watching_console_takes_control_when_the_controllers_lease_lapses(
        tmp_path: Path) -> None:
    """The controlling console died (its lease is not renewed): the one that watched takes
    control by itself once the lease has lapsed, and says who controls."""
    app = fake_app(tmp_path, user="bob")
    ghost = ControlLease(app.ctx.store.db, ttl=1.0, user="anna")
    assert ghost.acquire() is None                  # anna's console, which then dies

    async def go() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            await ready(pilot)
            assert not app.in_control and "anna" in app.holder_text
            await until(pilot, lambda: app.in_control, timeout=12.0,
                        what="control taken after the lapse")
            assert app.lease.held()

    run(go())
