"""The headlight housings (visual bodies) and the workpiece the hexapods' top plates are set for.

The current workpiece's housing sits on the plates at its pose of the installed layout; the
other housings wait on a trolley.
"""

from __future__ import annotations

import numpy as np

from engine.errors import BadInput
from sim.conventions import pose7_from_transform

from .config import CellConfig
from .poses import transform_from_euler, translation
from .scene import Scene
from .world import BulletWorld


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

    def place(self) -> None:
        """Put the current workpiece's housing on the hexapods, the other on its trolley."""
        sc = self._scene
        names = sc.solution.workpiece_names
        for name, body in sc.housings.items():
            if name == self.workpiece and name in names:
                j = names.index(name)
                w2l = transform_from_euler(np.asarray(sc.solution.workpieces[j]))
                self._world.set_base_pose(body, pose7_from_transform(sc.layout2world @ w2l))
            else:
                trolleys = [t for t in self._cfg.trolleys if not t.parts] or \
                    list(self._cfg.trolleys)
                T = transform_from_euler(trolleys[-1].pose) @ translation([0.0, 0.0, 0.85])
                self._world.set_base_pose(body, pose7_from_transform(T))
