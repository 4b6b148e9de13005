"""Motion-skill maths: rotations, point-to-point profiles, DMP, AL-DMP, generalisation and
recognition. Pure numpy/scipy (scikit-learn for recognition); no I/O, no clocks.

Conventions, stated once for the whole project:

* quaternions are ``[w, x, y, z]`` (scalar first);
* 7-vector poses are ``[x, y, z, qw, qx, qy, qz]``;
* Euler poses are ``[x, y, z, a, b, g]`` with ``R = Rx(a) Ry(b) Rz(g)`` (A.4).

The classes below are imported on first use (``from skills import ALDMP`` works as before), so
that importing :mod:`skills.errors` -- every front end does, to turn errors into messages --
does not load scipy and scikit-learn.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from . import errors

if TYPE_CHECKING:
    from .aldmp import ALDMP
    from .cartesian_dmp import CartesianDMP
    from .dmp import DMP
    from .family import SkillFamily
    from .recognition import SkillRecognizer
    from .trajectory import Trajectory


def __getattr__(name: str) -> object:
    """Import the public class ``name`` from its module when it is first asked for."""
    value: object
    if name == "ALDMP":
        from .aldmp import ALDMP as value
    elif name == "CartesianDMP":
        from .cartesian_dmp import CartesianDMP as value
    elif name == "DMP":
        from .dmp import DMP as value
    elif name == "SkillFamily":
        from .family import SkillFamily as value
    elif name == "SkillRecognizer":
        from .recognition import SkillRecognizer as value
    elif name == "Trajectory":
        from .trajectory import Trajectory as value
    else:
        raise AttributeError(f"module 'skills' has no attribute {name!r}; public names: "
                             f"{__all__}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})


__all__ = ["ALDMP", "DMP", "CartesianDMP", "SkillFamily", "SkillRecognizer", "Trajectory",
           "errors"]
