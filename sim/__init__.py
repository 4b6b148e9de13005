"""The cell's physical models: robot, hexapods, layout optimiser, collisions, PyBullet cell."""

from __future__ import annotations

import os
import sys


def _import_pybullet_quietly() -> None:
    """Import pybullet once with stderr silenced.

    pybullet's C extension prints its build time on stderr when it is imported, which would
    end up in every command's diagnostics (and in the JSON error documents on stderr). Later
    ``import pybullet`` statements get the cached module and print nothing.
    """
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError):      # no usable fd 2 (embedded interpreters): import as is
        import pybullet  # noqa: F401
        return
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(devnull, 2)
        finally:
            os.close(devnull)
        import pybullet  # noqa: F401
    finally:
        os.dup2(saved, 2)
        os.close(saved)


_import_pybullet_quietly()
