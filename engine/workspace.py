"""The cell workspace: the folder holding the skill store, behaviours and run data.

Resolution order: an explicit ``home`` (the CLI's ``--home DIR``) > ``$CELL_HOME`` > the user's
data directory, ``$XDG_DATA_HOME/adaptive-cell`` or ``~/.local/share/adaptive-cell``. The folder
is created on first use.

Layout::

    <home>/store/        skill store and other tables (engine.store.Database)
    <home>/behaviours/   behaviour YAML files (scanned by engine.where_used)
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from engine.errors import BadInput

#: Environment variable naming the workspace.
ENV_VAR = "CELL_HOME"
APP_NAME = "adaptive-cell"


def default_home(environ: Mapping[str, str] | None = None) -> Path:
    """The user's data directory for the cell (no ``$CELL_HOME`` involved)."""
    env = os.environ if environ is None else environ
    base = env.get("XDG_DATA_HOME") or str(Path("~/.local/share").expanduser())
    return Path(base) / APP_NAME


def resolve_home(home: str | os.PathLike[str] | None = None,
                 environ: Mapping[str, str] | None = None) -> Path:
    """Workspace folder: ``home`` > ``$CELL_HOME`` > :func:`default_home` (absolute)."""
    env = os.environ if environ is None else environ
    chosen = home if home not in (None, "") else env.get(ENV_VAR) or None
    path = Path(chosen).expanduser() if chosen is not None else default_home(env)
    return path.absolute()


@dataclass(frozen=True)
class Workspace:
    """Paths of one cell workspace."""

    root: Path

    @property
    def store_dir(self) -> Path:
        """Folder of the store database."""
        return self.root / "store"

    @property
    def behaviours_dir(self) -> Path:
        """Folder of behaviour YAML files."""
        return self.root / "behaviours"


def open_workspace(home: str | os.PathLike[str] | None = None,
                   environ: Mapping[str, str] | None = None, *, create: bool = True) -> Workspace:
    """Resolve and (by default) create the workspace folder.

    Raises
    ------
    BadInput
        When the path exists but is not a folder, or cannot be created.
    """
    root = resolve_home(home, environ)
    if root.exists() and not root.is_dir():
        raise BadInput(f"cell workspace {root} exists but is not a folder; pass --home DIR or "
                       f"set ${ENV_VAR} to a folder")
    if create:
        try:
            root.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise BadInput(f"cannot create the cell workspace {root} ({exc.strerror}); pass "
                           f"--home DIR or set ${ENV_VAR}") from None
    return Workspace(root)
