"""The headlight housings (visual bodies) and the workpiece the hexapods' top plates are set for.

The current workpiece's housing sits on the plates at its pose of the installed layout,
displaced by the run's variation (placement on the fixture, hexapod repeatability, calibration
error: :class:`sim.cell.variation.RunVariation`); the other housings wait on a trolley.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from engine.errors import BadInput
from sim.conventions import pose7_from_transform

from .config import CellConfig
from .poses import transform_from_euler, translation
from .scene import Scene
from .variation import RunVariation
from .world import BulletWorld

FloatArray = NDArray[np.float64]


class Housings:
    """The housings of the installed layout's workpieces and the current workpiece.

    Parameters
    ----------
    world : BulletWorld
    scene : Scene
        Its housing bodies and layout.
    cfg : CellConfig
        The trolleys and the initial workpiece (``hexapods.workpiece``).
    """

    def __init__(self, world: BulletWorld, scene: Scene, cfg: CellConfig) -> None:
        self._world = world
        self._scene = scene
        self._cfg = cfg
        #: The run's deviations (None: the nominal housing); set with :meth:`set_variation`.
        self.variation: RunVariation | None = None
        #: The workpiece of the installed layout the top plates are set for.
        self.workpiece = str(cfg.section("hexapods")["workpiece"])

    @property
    def names(self) -> list[str]:
        """The installed layout's workpieces."""
        return list(self._scene.solution.workpiece_names)

    def set_workpiece(self, name: str) -> None:
        """Record that the plates hold ``name`` now and put its housing on them."""
        if name not in self.names:
            raise BadInput(f"workpiece: expected one of {self.names}, got {name!r}")
        self.workpiece = name
        self.place()

    def set_variation(self, variation: RunVariation | None) -> None:
        """Use ``variation`` from now on and put the housing where it displaces it."""
        self.variation = variation
        self.place()

    def nominal2world(self) -> FloatArray | None:
        """(4, 4) nominal pose of the current workpiece's housing (None when the installed
        layout has no such workpiece)."""
        sc = self._scene
        names = sc.solution.workpiece_names
        if self.workpiece not in names:
            return None
        j = names.index(self.workpiece)
        return np.asarray(sc.layout2world @ transform_from_euler(
            np.asarray(sc.solution.workpieces[j])), dtype=np.float64)

    def delta2world(self) -> FloatArray:
        """(4, 4) true pose of the current housing times the inverse of its nominal pose
        (identity without variation): carries a nominal seat to the true one."""
        nominal = self.nominal2world()
        if self.variation is None or nominal is None:
            return np.eye(4)
        return np.asarray(nominal @ self.variation.housing_delta @ np.linalg.inv(nominal),
                          dtype=np.float64)

    def place(self) -> None:
        """Put the current workpiece's housing on the hexapods, the other on its trolley."""
        sc = self._scene
        for name, body in sc.housings.items():
            nominal = self.nominal2world() if name == self.workpiece else None
            if nominal is not None:
                delta = np.eye(4) if self.variation is None else self.variation.housing_delta
                self._world.set_base_pose(body, pose7_from_transform(nominal @ delta))
            else:
                trolleys = [t for t in self._cfg.trolleys if not t.parts] or \
                    list(self._cfg.trolleys)
                T = transform_from_euler(trolleys[-1].pose) @ translation([0.0, 0.0, 0.85])
                self._world.set_base_pose(body, pose7_from_transform(T))
