"""Calibrated component frames (:class:`engine.ports.ComponentFrames`), optionally persisted.

Frames start from the nominal couplings of ``cell.yaml`` (as installed) and are overwritten by
calibration (thesis 3.2: latch onto the coupling, read the tool pose from the joint angles,
store it). With a ``path``, the whole table is rewritten atomically after every ``set``
(temporary file + fsync + ``os.replace``) as JSON ``{"frames": {name: [x, y, z, qw, qx, qy,
qz]}}``; an existing file is read at start and wins over the nominal values.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from engine.errors import BadInput, NotFound
from engine.ports import check_frame_pose

FloatArray = NDArray[np.float64]


def write_json_atomic(path: Path, data: object) -> None:
    """Write ``data`` as JSON to ``path`` atomically (temp file in the same folder)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            json.dump(data, f, indent=1)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


class SimFrames:
    """See :class:`engine.ports.ComponentFrames` and the module docstring."""

    def __init__(self, nominal: Mapping[str, FloatArray], path: Path | None = None) -> None:
        self._frames = {k: np.asarray(v, dtype=np.float64).copy() for k, v in nominal.items()}
        self.path = path
        self.calibrated: set[str] = set()
        if path is not None and path.is_file():
            try:
                stored = json.loads(path.read_text(encoding="utf-8"))["frames"]
                for k, v in stored.items():
                    self._frames[str(k)] = check_frame_pose(v, str(k))
                    self.calibrated.add(str(k))
            except (OSError, ValueError, KeyError, TypeError) as exc:
                raise BadInput(f"{path}: not a frames file ({exc}); delete it to start from "
                               f"the nominal frames") from None

    def names(self) -> list[str]:
        """Known component names, sorted."""
        return sorted(self._frames)

    def get(self, name: str) -> FloatArray:
        """Pose (7,) of the component's coupling (NotFound if unknown)."""
        try:
            return self._frames[name].copy()
        except KeyError:
            raise NotFound(f"no frame named {name!r}; known: {self.names()}") from None

    def set(self, name: str, pose: ArrayLike) -> None:
        """Store a calibrated pose (7,) (and persist it)."""
        if not isinstance(name, str) or not name:
            raise BadInput(f"Expected a frame name, got {name!r}")
        self._frames[name] = check_frame_pose(pose, name)
        self.calibrated.add(name)
        if self.path is not None:
            write_json_atomic(self.path, {"frames": {k: self._frames[k].tolist()
                                                     for k in sorted(self.calibrated)}})
