"""Motion-skill maths: rotations, point-to-point profiles, DMP, AL-DMP, generalisation and
recognition. Pure numpy/scipy (scikit-learn for recognition); no I/O, no clocks.

Conventions, stated once for the whole project:

* quaternions are ``[w, x, y, z]`` (scalar first);
* 7-vector poses are ``[x, y, z, qw, qx, qy, qz]``;
* Euler poses are ``[x, y, z, a, b, g]`` with ``R = Rx(a) Ry(b) Rz(g)`` (A.4).
"""

from __future__ import annotations

from . import errors
from .aldmp import ALDMP
from .cartesian_dmp import CartesianDMP
from .dmp import DMP
from .family import SkillFamily
from .trajectory import Trajectory


def __getattr__(name: str) -> object:
    """Load :class:`SkillRecognizer` (and scikit-learn with it) only when it is asked for."""
    if name == "SkillRecognizer":
        from .recognition import SkillRecognizer

        return SkillRecognizer
    raise AttributeError(f"module 'skills' has no attribute {name!r}")


__all__ = ["ALDMP", "DMP", "CartesianDMP", "SkillFamily", "SkillRecognizer", "Trajectory",
           "errors"]
