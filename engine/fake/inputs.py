"""Wrist inputs and component frames of the fake cell."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import BadInput, NotFound
from ..events import WristEventQueue
from ..ports import Clock, check_frame_pose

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
        self._frames[name] = check_frame_pose(pose, name)
