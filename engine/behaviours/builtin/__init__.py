"""Behaviours the engine ships for its own use cases (not operator work): ``recover``.

They are package data, run like any behaviour file (so they hold the cell's run lock, are
journalled, listed by ``cell runs ls`` and can be preempted), and are never copied into a
workspace. :data:`FOLDER` is where they are.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

#: The folder of the built-in behaviour files.
FOLDER = Path(str(resources.files(__name__)))
