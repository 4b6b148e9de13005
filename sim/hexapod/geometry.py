"""Geometry of a passive hexapod (thesis 2.1.4.3, 3.1.1, Fig. 3.2).

No dimensions of the real JSI hexapod are published, so every default below is **ASSUMED**
(chosen to agree with the thesis's own constraints: bases inside +-0.2 m boxes and 0.28 m apart,
xi_max = pi/6). Override any of them in the problem file.

Default joint layout (a standard 6-6 Gough-Stewart layout, ASSUMED): the base joints sit in
three pairs on a circle of radius 0.12 m at azimuths 0, 120, 240 deg +- 10 deg; the top joints
sit in three pairs on a circle of radius 0.07 m at 60, 180, 300 deg +- 10 deg (the top pattern
is turned by 60 deg). Leg k joins base joint k to the nearest top joint of the neighbouring top
pair, so the legs are pairwise crossed (base -10 deg -> top -50 deg, base +10 deg -> top +50 deg,
...). With z0 = 0.25 m every leg is 0.2625 m long and leans 17.8 deg in the neutral pose T0.
All joints lie in the z = 0 plane of their plate frame.

Validation (:class:`HexapodGeometry` refuses with a :class:`GeometryError` naming the field):
every dimension within :data:`MAX_DIMENSION` m and every angle within :data:`MAX_ANGLE` rad (a
hexapod is not larger than a room; this keeps absurd numbers away from the solvers and FCL),
and no degenerate geometry: two joints of one plate closer than :data:`MIN_SEPARATION`, the
joints of a plate on one line, a leg shorter than :data:`MIN_SEPARATION` in the neutral pose
T0, or a platform whose leg Jacobian at T0 is singular (condition number above
:data:`MAX_CONDITION`; e.g. six parallel legs, or all legs through one line).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import GeometryError

FloatArray = NDArray[np.float64]

#: Largest absolute joint coordinate, leg length, height, plate radius or centring offset (m).
MAX_DIMENSION = 10.0
#: Largest absolute angle of the geometry (the centring pose's Euler angles) (rad).
MAX_ANGLE = 100.0
#: Smallest distance between two joints of a plate, and shortest neutral leg (m).
MIN_SEPARATION = 1e-3
#: Largest condition number of the leg Jacobian at T0 of a usable platform.
MAX_CONDITION = 1e8

#: ASSUMED default radius of the base joint circle (m).
DEFAULT_BASE_RADIUS = 0.12
#: ASSUMED default radius of the top joint circle (m).
DEFAULT_TOP_RADIUS = 0.07
#: ASSUMED half separation of a joint pair (rad).
DEFAULT_PAIR_HALF_ANGLE = float(np.deg2rad(10.0))
#: Base joint azimuths of the default layout (rad), leg order k = 0..5.
BASE_AZIMUTHS = np.deg2rad([-10.0, 10.0, 110.0, 130.0, 230.0, 250.0])
#: Top joint azimuths of the default layout (rad), leg order k = 0..5.
TOP_AZIMUTHS = np.deg2rad([-50.0, 50.0, 70.0, 170.0, 190.0, 290.0])


def joints_on_circle(radius: float, azimuths: ArrayLike) -> FloatArray:
    """Joint centres on a circle in the plate's z = 0 plane.

    Parameters
    ----------
    radius : float
        Circle radius (m).
    azimuths : array-like, shape (6,)
        Azimuth of each joint about the plate z axis (rad).

    Returns
    -------
    joints : ndarray, shape (6, 3)
        Joint centres in the plate frame (m).
    """
    az = np.asarray(azimuths, dtype=np.float64)
    return np.stack([radius * np.cos(az), radius * np.sin(az), np.zeros_like(az)], axis=-1)


def _interval(value: Any, name: str, *, positive: bool = False) -> tuple[float, float]:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise GeometryError(f"Expected {name} to be [low, high], got {value!r}") from None
    if arr.shape != (2,) or not np.all(np.isfinite(arr)):
        raise GeometryError(f"Expected {name} to be two finite numbers [low, high], got {value!r}")
    lo, hi = float(arr[0]), float(arr[1])
    if lo > hi:
        raise GeometryError(f"Expected {name} low <= high, got [{lo}, {hi}]; swap the bounds")
    if positive and lo <= 0.0:
        raise GeometryError(f"Expected {name} low > 0, got [{lo}, {hi}]")
    return lo, hi


def _matrix(value: Any, name: str, shape: tuple[int, ...]) -> FloatArray:
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise GeometryError(f"Expected {name} with shape {shape}, got {value!r}") from None
    if arr.shape != shape:
        raise GeometryError(f"Expected {name} with shape {shape}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise GeometryError(f"Expected finite values in {name}, got {arr.tolist()}")
    limit = np.full(arr.shape, MAX_DIMENSION)
    if shape == (6,):  # a pose [x, y, z, a, b, g]
        limit[3:] = MAX_ANGLE
    worst = np.unravel_index(int(np.argmax(np.abs(arr) / limit)), arr.shape)
    if abs(arr[worst]) > limit[worst]:
        unit = "rad" if shape == (6,) and worst[0] >= 3 else "m"
        raise GeometryError(f"Expected {name} within +-{limit[worst]:g} {unit}, got "
                            f"{arr[worst]:g} at {list(map(int, worst))}; check the units (m, "
                            "rad)")
    arr.setflags(write=False)
    return arr


def _number(value: Any, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise GeometryError(f"Expected {name} to be a positive number, got {value!r}") from None
    if not np.isfinite(v) or v <= 0.0:
        raise GeometryError(f"Expected {name} > 0, got {v}")
    return v


def _check_plate(joints: FloatArray, name: str) -> None:
    """Refuse coincident or collinear joints of one plate."""
    for i in range(6):
        for j in range(i + 1, 6):
            gap = float(np.linalg.norm(joints[i] - joints[j]))
            if gap < MIN_SEPARATION:
                raise GeometryError(
                    f"Expected the {name} to be at least {MIN_SEPARATION * 1000:g} mm apart, "
                    f"got {name}[{i}] and {name}[{j}] {gap * 1000:.3g} mm apart (coincident "
                    "joints); give six distinct joints")
    spread = np.linalg.svd(joints - joints.mean(axis=0), compute_uv=False)
    if spread[1] < MIN_SEPARATION:
        raise GeometryError(f"Expected the {name} to span a plate, got six joints on one line "
                            f"(second extent {spread[1] * 1000:.3g} mm); place them around a "
                            "circle")


def leg_jacobian(base_joints: FloatArray, top_joints: FloatArray, top2base: FloatArray
                 ) -> FloatArray:
    """Jacobian of the leg lengths d_k with respect to a top-plate twist, shape (6, 6).

    Row k is [u_k, (R t_k) x u_k]: the unit leg vector u_k (base frame) and its moment about
    the top-plate origin (R t_k the top joint relative to it) -- the Plücker line of leg k.
    The platform is singular (an uncontrolled motion at this pose) where the rank is < 6.

    Parameters
    ----------
    base_joints, top_joints : ndarray, shape (6, 3)
        v_b,k (base frame) and v_t,k (top-plate frame) (m).
    top2base : ndarray, shape (4, 4)
        Top-plate pose in the base frame.
    """
    R, p = top2base[:3, :3], top2base[:3, 3]
    arm = top_joints @ R.T
    legs = p + arm - base_joints
    u = legs / np.linalg.norm(legs, axis=1, keepdims=True)
    return np.hstack([u, np.cross(arm, u)])


def _check_platform(geom: HexapodGeometry) -> None:
    """Refuse zero-length legs and a singular platform at the neutral pose T0."""
    T0 = neutral_top2base(geom)
    legs = T0[:3, 3] + geom.top_joints - geom.base_joints
    lengths = np.linalg.norm(legs, axis=1)
    k = int(np.argmin(lengths))
    if lengths[k] < MIN_SEPARATION:
        raise GeometryError(f"Expected every leg longer than {MIN_SEPARATION * 1000:g} mm in "
                            f"the neutral pose, got leg {k} of {lengths[k] * 1000:.3g} mm "
                            "(zero-length leg); raise neutral_height or move the joints")
    sv = np.linalg.svd(leg_jacobian(geom.base_joints, geom.top_joints, T0), compute_uv=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0.0 else float("inf")
    if not cond <= MAX_CONDITION:
        raise GeometryError(f"Expected a platform that the six legs hold rigidly, got a "
                            f"singular one in the neutral pose (leg Jacobian condition number "
                            f"{cond:.3g} > {MAX_CONDITION:g}: parallel legs or legs through "
                            "one line); turn the top joints against the base joints")


@dataclass(frozen=True, eq=False)
class HexapodGeometry:
    """Dimensions and limits of one passive hexapod (3.1, 3.7, 3.14, 3.17).

    Parameters
    ----------
    base_joints : array-like, shape (6, 3)
        Leg joint centres v_b,k on the base plate, base frame b (m) (3.1).
    top_joints : array-like, shape (6, 3)
        Leg joint centres v_t,k on the top plate, top-plate frame t (m). Leg k joins
        ``base_joints[k]`` to ``top_joints[k]``.
    leg_length : (float, float)
        [d_min, d_max], joint-centre distance of a leg (m) (3.7).
    base_joint_angle : (float, float)
        [phi_b,min, phi_b,max], angle between a leg and the base z axis (rad) (3.7).
    top_joint_angle : (float, float)
        [phi_t,min, phi_t,max], angle between a leg and the top-plate z axis (rad) (3.5, 3.7).
    neutral_height : float
        z0 of the neutral pose T0 (3.14) (m).
    max_top_rotation : float
        xi_max, the largest allowed ||log R|| of the top plate relative to T0 (rad) (3.17).
    centering : array-like, shape (6,)
        Pose C_i of the centring element on the top plate, [x, y, z, a, b, g] (m, rad) (3.9).
    leg_radius : float
        Leg radius for collision models and plots (m), ASSUMED.
    base_plate_radius, top_plate_radius : float
        Plate radii for collision models and plots (m), ASSUMED.
    """

    base_joints: FloatArray = field(
        default_factory=lambda: joints_on_circle(DEFAULT_BASE_RADIUS, BASE_AZIMUTHS))
    top_joints: FloatArray = field(
        default_factory=lambda: joints_on_circle(DEFAULT_TOP_RADIUS, TOP_AZIMUTHS))
    leg_length: tuple[float, float] = (0.20, 0.32)
    base_joint_angle: tuple[float, float] = (0.0, 0.698)
    top_joint_angle: tuple[float, float] = (0.0, 0.698)
    neutral_height: float = 0.25
    max_top_rotation: float = float(np.pi / 6.0)
    centering: FloatArray = field(
        default_factory=lambda: np.array([0.0, 0.0, 0.03, 0.0, 0.0, 0.0]))
    leg_radius: float = 0.015
    base_plate_radius: float = 0.14
    top_plate_radius: float = 0.09

    def __post_init__(self) -> None:
        s = object.__setattr__
        s(self, "base_joints", _matrix(self.base_joints, "base_joints", (6, 3)))
        s(self, "top_joints", _matrix(self.top_joints, "top_joints", (6, 3)))
        s(self, "centering", _matrix(self.centering, "centering", (6,)))
        s(self, "leg_length", _interval(self.leg_length, "leg_length", positive=True))
        if self.leg_length[0] < MIN_SEPARATION or self.leg_length[1] > MAX_DIMENSION:
            raise GeometryError(f"Expected leg_length within [{MIN_SEPARATION:g}, "
                                f"{MAX_DIMENSION:g}] m, got {list(self.leg_length)}")
        for name in ("base_joint_angle", "top_joint_angle"):
            lo, hi = _interval(getattr(self, name), name)
            if lo < 0.0 or hi > np.pi:
                raise GeometryError(f"Expected {name} within [0, pi] rad, got [{lo}, {hi}]")
            s(self, name, (lo, hi))
        for name in ("neutral_height", "max_top_rotation", "leg_radius", "base_plate_radius",
                     "top_plate_radius"):
            s(self, name, _number(getattr(self, name), name))
        if self.max_top_rotation > np.pi:
            raise GeometryError(
                f"Expected max_top_rotation <= pi rad, got {self.max_top_rotation}")
        for name in ("neutral_height", "leg_radius", "base_plate_radius", "top_plate_radius"):
            if getattr(self, name) > MAX_DIMENSION:
                raise GeometryError(f"Expected {name} <= {MAX_DIMENSION:g} m, got "
                                    f"{getattr(self, name):g}; check the units (m)")
        _check_plate(self.base_joints, "base_joints")
        _check_plate(self.top_joints, "top_joints")
        _check_platform(self)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON types (lists of floats); :meth:`from_dict` round-trips exactly."""
        out: dict[str, Any] = {}
        for f in fields(self):
            v = getattr(self, f.name)
            out[f.name] = np.asarray(v).tolist() if isinstance(v, np.ndarray | tuple) else v
        return out

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> HexapodGeometry:
        """Build from a mapping of field names; missing keys take the (ASSUMED) defaults.

        Raises
        ------
        GeometryError
            For an unknown key or a malformed value (the message names the key).
        """
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise GeometryError(
                f"Unknown hexapod key(s) {unknown}; expected some of {sorted(names)}")
        return cls(**d)


def default_geometry() -> HexapodGeometry:
    """The ASSUMED default hexapod (see the module docstring)."""
    return HexapodGeometry()


def neutral_top2base(geom: HexapodGeometry | None = None) -> FloatArray:
    """The neutral pose T0 of the top plate in the base frame (3.14).

    Parameters
    ----------
    geom : HexapodGeometry, optional
        Geometry giving z0; the default geometry when omitted.

    Returns
    -------
    top2base : ndarray, shape (4, 4)
        [[I, (0, 0, z0)], [0, 1]].
    """
    z0 = (geom or default_geometry()).neutral_height
    T = np.eye(4)
    T[2, 3] = z0
    return T
