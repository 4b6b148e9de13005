"""Motion-skill maths: rotations, point-to-point profiles, DMP, AL-DMP, generalisation and
recognition. Pure numpy/scipy (scikit-learn for recognition); no I/O, no clocks.

Quaternions are ``[w, x, y, z]`` (scalar first) everywhere in this project; poses as
7-vectors are ``[x, y, z, qw, qx, qy, qz]``; Euler poses are ``[x, y, z, a, b, g]`` with
``R = Rx(a) Ry(b) Rz(g)`` (A.4).
"""

from __future__ import annotations

from . import errors

__all__ = ["errors"]
