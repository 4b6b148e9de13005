"""The current screen as plain text, for tests.

Textual 8 has no public plain-text export (``App.export_screenshot`` returns SVG and is built on
the same compositor call), so this test helper reads the compositor directly; textual is pinned
in pyproject.toml.
"""

from __future__ import annotations

import io
from typing import Any

from rich.console import Console
from textual.app import App


def screen_text(app: App[Any]) -> str:
    """Text of every row of the app's current screen (what an operator reads), no styles."""
    width, height = app.size
    console = Console(width=width, height=height, file=io.StringIO(), force_terminal=True,
                      color_system=None, record=True, legacy_windows=False, safe_box=False)
    render = app.screen._compositor.render_update(full=True,
                                                  screen_stack=app._background_screens)
    console.print(render)
    return console.export_text(styles=False)
