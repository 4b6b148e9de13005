"""The State machine panel at 80 columns: every outcome's target readable (the panel used to
cut each state's line at its edge, ``fixture reconfigure_hexapods  done→home fai…``), the
current state highlighted and kept in view; the text a pure function of (behaviour, current
state, width)."""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path
from typing import Any

from _screen_text import screen_text
from _tui_helpers import fake_app, run, until

from console.tui.screens.sequences import SequencesScreen
from console.tui.widgets.state_graph import (
    CONTINUATION_INDENT,
    StateGraph,
    current_line,
    graph_entries,
    graph_text,
)
from engine.behaviours.format import load_tree

EXAMPLES = files("engine.behaviours") / "examples"


def _x07(folder: Path) -> Any:
    folder.mkdir(parents=True, exist_ok=True)
    for item in EXAMPLES.iterdir():
        if item.name.endswith(".yaml"):
            (folder / item.name).write_text(item.read_text(encoding="utf-8"), encoding="utf-8")
    return load_tree(folder / "headlight_x07.yaml", folder)


def _arrows(tree: Any) -> set[str]:
    return {a for e in graph_entries(tree) for a in e.arrows}


def test_every_transition_target_is_on_a_line_no_wider_than_the_panel(tmp_path: Path) -> None:
    tree = _x07(tmp_path / "beh")
    arrows = _arrows(tree)
    assert len(arrows) > 10 and "done→home" in arrows
    for width in (34, 46, 80):
        text = graph_text(tree, "", width)
        lines = text.plain.split("\n")
        assert max(len(s) for s in lines) <= width, width
        assert not any(s.endswith("…") for s in lines), width
        words = set(" ".join(lines).split())
        assert arrows <= words, (width, arrows - words)
    # narrower than an arrow: wrapped inside it, still within the width
    assert max(len(s) for s in graph_text(tree, "home", 20).plain.split("\n")) <= 20
    # wide enough: one line per state, as before
    assert len(graph_text(tree, "", 200).plain.split("\n")) == len(graph_entries(tree))


def test_transitions_continue_indented_under_their_state(tmp_path: Path) -> None:
    tree = _x07(tmp_path / "beh")
    lines = graph_text(tree, "", 46).plain.split("\n")
    assert lines[0] == "  fixture reconfigure_hexapods"
    assert lines[1] == "  " + " " * CONTINUATION_INDENT + "done→home failed→failed"


def test_the_current_state_is_marked_and_highlighted(tmp_path: Path) -> None:
    tree = _x07(tmp_path / "beh")
    text = graph_text(tree, "home", 46)
    lines = text.plain.split("\n")
    row = current_line(tree, "home", 46)
    assert row == 2 and lines[row].startswith("▶ home move_joint_pose")
    assert lines[row + 1].strip() == "done→pick_gripper failed→failed"
    assert sum(s.startswith("▶") for s in lines) == 1
    # the state's lines, continuation included, carry the highlight; the others do not
    offsets = [0]
    for line in lines:
        offsets.append(offsets[-1] + len(line) + 1)
    highlighted = {i for i in range(len(lines)) for span in text.spans
                   if "on green" in str(span.style)
                   and span.start < offsets[i + 1] - 1 and span.end > offsets[i]}
    assert highlighted == {row, row + 1}
    assert graph_text(tree, "", 46).plain == graph_text(tree, "", 46).plain  # pure
    assert current_line(tree, "", 46) is None
    assert graph_text(None).plain == "select a behaviour"


def test_the_panel_shows_every_target_of_headlight_x07_at_80x24(tmp_path: Path) -> None:
    app = fake_app(tmp_path, cell_factory=None)
    tree = _x07(app.ctx.workspace.behaviours_dir)
    arrows = _arrows(tree)

    async def go() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            await until(pilot, lambda: app.control_known, what="control")
            await pilot.press("f3")
            await until(pilot, lambda: isinstance(app.screen, SequencesScreen)
                        and "headlight_x07" in app.screen.trees, timeout=20.0,
                        what="the behaviours")
            screen = app.screen
            assert isinstance(screen, SequencesScreen)
            graph = screen.query_one(StateGraph)
            await until(pilot, lambda: graph.tree is not None
                        and graph.tree.name == "headlight_x07", what="the state machine")
            await pilot.pause(0.1)
            assert graph.max_scroll_y > 0                  # it does not fit: it scrolls
            seen: set[str] = set()
            y = 0
            while True:
                graph.scroll_to(y=y, animate=False)
                await pilot.pause(0.05)
                text = screen_text(app)
                lines = text.splitlines()
                assert len(lines) == 24 and max(len(s) for s in lines) <= 80
                panel = [s[30:] for s in lines]              # right of the 30-column left side
                assert not any("…" in s for s in panel), text
                seen |= {w for s in panel for w in s.replace("│", " ").split()}
                if y >= graph.max_scroll_y:
                    break
                y += graph.scrollable_content_region.height
            assert arrows <= seen, arrows - seen

    run(go())
