"""A part trolley's calibration coupling: a part fixed in the cell (it never moves)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from engine.interlocks import Attachment
from sim.conventions import pose7_from_transform

from ..poses import transform_from_euler, translation
from .base import Part
from .latch import Latch

FloatArray = NDArray[np.float64]

#: The calibration coupling in the trolley's floor frame: at its top corner
#: (``CORNER2TROLLEY``), facing up (``COUPLING2CORNER``).
CORNER2TROLLEY = translation([0.22, 0.15, 0.82])
COUPLING2CORNER = transform_from_euler([0, 0, 0, np.pi, 0, 0])


class TrolleyModel(Part):
    """A trolley, latched onto for calibration; the arm cannot move while latched.

    Parameters
    ----------
    name : str
    trolley2world : ndarray, shape (4, 4)
        Pose of the trolley's floor frame.
    """

    kind = "trolley"

    def __init__(self, name: str, trolley2world: FloatArray) -> None:
        super().__init__(name)
        self._coupling2world = trolley2world @ CORNER2TROLLEY @ COUPLING2CORNER
        self._pose = pose7_from_transform(self._coupling2world)

    @property
    def fixed(self) -> bool:
        """Always: a trolley does not move."""
        return True

    def coupling2world(self) -> FloatArray:
        """(4, 4) pose of the calibration coupling."""
        return self._coupling2world.copy()

    def coupling_pose(self) -> FloatArray:
        """Pose (7,) of the calibration coupling."""
        return self._pose.copy()

    def attachment(self) -> Attachment:
        """Latched onto a part fixed in the cell."""
        return Attachment.fixed(self.name)

    def attach(self, latch: Latch, target2world: FloatArray) -> None:
        """The trolley stands still: the tool frame is held where it is."""
        latch.fix(None, target2world)
