"""Wrist inputs and component frames of the fake cell."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import BadInput, NotFound
from ..events import WristEventQueue
from ..ports import Clock

FloatArray = NDArray[np.float64]


class FakeWrist(WristEventQueue):
    """The fake cell's wrist: the shared :class:`engine.events.WristEventQueue` on the cell clock.

    Tests and scripts press it with :meth:`press` (switches flip, or go to ``value``; buttons
    are momentary) exactly as on the simulated cell's wrist.

    Parameters
    ----------
    clock : Clock
        The fake cell's clock; stamps every event.
    """

    def __init__(self, clock: Clock) -> None:
        super().__init__(clock.now)


def check_pose(pose: ArrayLike, name: str) -> FloatArray:
    """A finite (7,) pose with a unit quaternion (normalised within 1e-3), else BadInput."""
    try:
        p = np.asarray(pose, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise BadInput(f"Expected {name} as 7 numbers [x, y, z, qw, qx, qy, qz]") from err
    if p.shape != (7,) or not np.all(np.isfinite(p)):
        raise BadInput(f"Expected {name} as 7 finite numbers [x, y, z, qw, qx, qy, qz], got "
                       f"shape {p.shape}")
    n = float(np.linalg.norm(p[3:]))
    if abs(n - 1.0) > 1e-3:
        raise BadInput(f"Expected a unit quaternion in {name}[3:], got norm {n:.4f}")
    return np.concatenate([p[:3], p[3:] / n])


class FakeFrames:
    """Calibrated component frames, starting from the configured coupling poses."""

    def __init__(self, initial: dict[str, FloatArray]) -> None:
        self._frames = {k: v.copy() for k, v in initial.items()}

    def names(self) -> list[str]:
        """Known component names, sorted."""
        return sorted(self._frames)

    def get(self, name: str) -> FloatArray:
        """Pose (7,) of a component's coupling (NotFound if unknown)."""
        if name not in self._frames:
            raise NotFound(f"No frame named {name!r}; known frames: {self.names()}")
        return self._frames[name].copy()

    def set(self, name: str, pose: ArrayLike) -> None:
        """Store a calibrated pose (7,)."""
        if not name:
            raise BadInput("Expected a non-empty frame name")
        self._frames[name] = check_pose(pose, f"frame {name!r}")
