"""The cell's physical models: robot, hexapods, layout optimiser, collisions, PyBullet cell.

pybullet's C extension prints its build time on stderr when it is imported, which would end up
in every command's diagnostics (and in the JSON error documents on stderr). Importing this
package does not import pybullet (a process that only solves layouts never needs it); it
installs an import hook instead, so that whichever module first imports pybullet after this
package does so with stderr silenced (looking pybullet up, ``importlib.util.find_spec``, does
not use the hook up). Later ``import pybullet`` statements get the cached
module and print nothing.
"""

from __future__ import annotations

import contextlib
import importlib.abc
import importlib.machinery
import os
import sys
import types
from collections.abc import Iterator, Sequence


@contextlib.contextmanager
def _stderr_silenced() -> Iterator[None]:
    """File descriptor 2 points to /dev/null inside the block (as is when there is none)."""
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError, AttributeError):  # no usable fd 2 (embedded interpreters)
        yield
        return
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(devnull, 2)
        finally:
            os.close(devnull)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


class _QuietLoader(importlib.abc.Loader):
    """Runs another loader's ``create_module`` and ``exec_module`` with stderr silenced."""

    def __init__(self, loader: importlib.abc.Loader) -> None:
        self._loader = loader

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> types.ModuleType | None:
        with _stderr_silenced():
            return self._loader.create_module(spec)

    def exec_module(self, module: types.ModuleType) -> None:
        with _stderr_silenced():
            self._loader.exec_module(module)


class _QuietPybulletFinder(importlib.abc.MetaPathFinder):
    """Finds ``pybullet`` on ``sys.path`` and wraps its loader in a :class:`_QuietLoader`;
    finds nothing else. Once pybullet is imported the import system no longer asks."""

    def find_spec(self, fullname: str, path: Sequence[str] | None,
                  target: types.ModuleType | None = None
                  ) -> importlib.machinery.ModuleSpec | None:
        if fullname != "pybullet":
            return None
        spec = importlib.machinery.PathFinder.find_spec(fullname, path, target)
        if spec is not None and spec.loader is not None:
            spec.loader = _QuietLoader(spec.loader)
        return spec


if "pybullet" not in sys.modules and not any(
        isinstance(f, _QuietPybulletFinder) for f in sys.meta_path):
    sys.meta_path.insert(0, _QuietPybulletFinder())
