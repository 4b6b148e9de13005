"""Visual-only bodies of the simulated cell: headlight housings and telescoping hexapod legs."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from sim.conventions import pose7_from_transform

from .poses import transform_from_euler, translation

if TYPE_CHECKING:
    from .core import CellCore


def place_housings(core: CellCore) -> None:
    """Put the current workpiece's housing on the hexapods, the other on its trolley."""
    sc = core.scene
    names = sc.solution.workpiece_names
    for name, body in sc.housings.items():
        if name == core.workpiece and name in names:
            j = names.index(name)
            w2l = transform_from_euler(np.asarray(sc.solution.workpieces[j]))
            core.world.set_base_pose(body, pose7_from_transform(sc.layout2world @ w2l))
        else:
            trolleys = [t for t in core.cfg.trolleys if not t.parts] or list(core.cfg.trolleys)
            T = transform_from_euler(trolleys[-1].pose) @ translation([0.0, 0.0, 0.85])
            core.world.set_base_pose(body, pose7_from_transform(T))

def update_legs(core: CellCore) -> None:
    """Place the telescoping leg visuals from the plate poses (before rendering)."""
    for h in core.hexapods.values():
        hb = h.bodies
        T = core.top2base(hb.name)
        g = hb.geometry
        tops = (T[:3, :3] @ g.top_joints.T).T + T[:3, 3]
        for k, (lower, upper) in enumerate(hb.legs):
            b = hb.base2world @ np.append(g.base_joints[k], 1.0)
            t = hb.base2world @ np.append(tops[k], 1.0)
            d = t[:3] - b[:3]
            z = d / np.linalg.norm(d)
            x = np.cross([0.0, 1.0, 0.0], z) if abs(z[1]) < 0.9 else np.cross([1, 0, 0], z)
            x = x / np.linalg.norm(x)
            R = np.column_stack([x, np.cross(z, x), z])
            Tl = np.eye(4)
            Tl[:3, :3] = R
            Tl[:3, 3] = b[:3]
            core.world.set_base_pose(lower, pose7_from_transform(Tl))
            Tl[:3, 3] = t[:3]
            core.world.set_base_pose(upper, pose7_from_transform(Tl))
