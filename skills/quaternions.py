"""Unit quaternions ``[w, x, y, z]`` (scalar first): algebra, axis-angle and SLERP.

Thesis A.1.3 (quaternions) and A.2.2.2 (SLERP, A.29-A.37). A quaternion ``q`` rotates a
vector ``p`` by ``q p q*``; ``q`` and ``-q`` are the same orientation. Public functions validate
their input once (:func:`check_quaternion`) and then call unchecked private kernels
(``_multiply``, ``_slerp``, ...), which are vectorised over leading axes. The names are
re-exported by :mod:`skills.rotations`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import RotationError, ShapeError
from .validation import check_finite

FloatArray = NDArray[np.float64]

QUATERNION_TOLERANCE = 1e-4
"""Largest accepted deviation of ``|q|`` from 1; inputs within it are normalised."""

_CONJ = np.array([1.0, -1.0, -1.0, -1.0])


def _as_float(a: ArrayLike, name: str) -> FloatArray:
    try:
        return np.asarray(a, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"Expected {name} to be a numeric array, got {type(a).__name__}: {exc}"
                         ) from None


def check_last_axis(a: ArrayLike, name: str, size: int, what: str,
                    ndim: int | None = None) -> FloatArray:
    """Return ``a`` as a finite float64 array whose last axis has ``size`` entries.

    Parameters
    ----------
    a : array-like, shape (..., size)
        The input.
    name : str
        Name used in error messages.
    size : int
        Required length of the last axis.
    what : str
        Meaning of one row, for the message (e.g. ``"[w, x, y, z]"``).
    ndim : int or None, optional
        Required number of dimensions, if any.
    """
    arr = _as_float(a, name)
    if arr.ndim == 0 or arr.shape[-1] != size or (ndim is not None and arr.ndim != ndim):
        want = f"({size},)" if ndim == 1 else (
            f"(n, {size})" if ndim == 2 else f"(..., {size})")
        raise ShapeError(f"Expected {name} with shape {want} as {what}, got an array of shape "
                         f"{arr.shape}")
    return check_finite(arr, name)


def check_quaternion(q: ArrayLike, name: str = "q", tol: float = QUATERNION_TOLERANCE,
                     ndim: int | None = None) -> FloatArray:
    """Validate unit quaternion(s) ``[w, x, y, z]`` and return them normalised.

    Parameters
    ----------
    q : array-like, shape (..., 4)
        Quaternion(s), scalar first.
    name : str, optional
        Name used in error messages.
    tol : float, optional
        Largest accepted ``| |q| - 1 |``; within it ``q`` is divided by its norm.
    ndim : int or None, optional
        Required number of dimensions (1 for a single quaternion, 2 for a sequence).

    Returns
    -------
    ndarray, shape (..., 4)
        Unit quaternion(s), float64.

    Raises
    ------
    ShapeError
        Wrong shape. NonFiniteError: NaN or inf. RotationError: not unit length within ``tol``.
    """
    arr = check_last_axis(q, name, 4, "[w, x, y, z]", ndim)
    norm = np.linalg.norm(arr, axis=-1, keepdims=True)
    bad = np.abs(norm[..., 0] - 1.0) > tol
    if np.any(bad):
        where = tuple(int(i) for i in np.argwhere(bad)[0])
        at = f" at index {where}" if where else ""
        raise RotationError(
            f"Expected a unit quaternion {name} (|q| within {tol:g} of 1), got |q| = "
            f"{float(norm[where][0]):.6g}{at}; normalise it with q / np.linalg.norm(q)")
    return arr / norm


def _multiply(p: FloatArray, q: FloatArray) -> FloatArray:
    pw, px, py, pz = np.moveaxis(p, -1, 0)
    qw, qx, qy, qz = np.moveaxis(q, -1, 0)
    return np.stack([pw * qw - px * qx - py * qy - pz * qz,
                     pw * qx + px * qw + py * qz - pz * qy,
                     pw * qy - px * qz + py * qw + pz * qx,
                     pw * qz + px * qy - py * qx + pz * qw], axis=-1)


def quaternion_multiply(p: ArrayLike, q: ArrayLike) -> FloatArray:
    """Hamilton product ``p * q`` (rotate by ``q`` first, then by ``p``).

    Parameters
    ----------
    p, q : array-like, shape (..., 4)
        Unit quaternions ``[w, x, y, z]``; leading axes broadcast.

    Returns
    -------
    ndarray, shape (..., 4)
    """
    return _multiply(check_quaternion(p, "p"), check_quaternion(q, "q"))


def quaternion_conjugate(q: ArrayLike) -> FloatArray:
    """Conjugate ``q* = [w, -x, -y, -z]`` (the inverse of a unit quaternion), shape (..., 4)."""
    return check_quaternion(q) * _CONJ


def _compact_from_quaternion(q: FloatArray) -> FloatArray:
    q = np.where(q[..., :1] < 0.0, -q, q)
    u = q[..., 1:]
    theta = 2.0 * np.arctan2(np.linalg.norm(u, axis=-1), q[..., 0])
    # theta / sin(theta/2) written with sinc: no 0/0 at theta = 0.
    return (2.0 / np.sinc(theta / (2.0 * np.pi)))[..., None] * u


def compact_axis_angle_from_quaternion(q: ArrayLike) -> FloatArray:
    """Rotation vector ``theta * n`` (full angle, ``0 <= theta <= pi``) of quaternion(s).

    Parameters
    ----------
    q : array-like, shape (..., 4)
        Unit quaternions ``[w, x, y, z]``.

    Returns
    -------
    ndarray, shape (..., 3)
        Exponential coordinates; ``q`` and ``-q`` give the same vector except at
        ``theta = pi``, where either sign of the axis is returned (both are the same rotation).
    """
    return _compact_from_quaternion(check_quaternion(q))


def _quaternion_from_compact(a: FloatArray) -> FloatArray:
    theta = np.linalg.norm(a, axis=-1)
    w = np.cos(0.5 * theta)
    # sin(theta/2)/theta = 0.5 sinc(theta / 2pi): exact at theta = 0.
    u = (0.5 * np.sinc(theta / (2.0 * np.pi)))[..., None] * a
    return np.concatenate([w[..., None], u], axis=-1)


def quaternion_from_compact_axis_angle(a: ArrayLike) -> FloatArray:
    """Unit quaternion of rotation vector(s) ``a = theta * n``.

    Parameters
    ----------
    a : array-like, shape (..., 3)
        Rotation vectors [rad]; any magnitude.

    Returns
    -------
    ndarray, shape (..., 4)
        ``[cos(theta/2), sin(theta/2) n]``.
    """
    return _quaternion_from_compact(check_last_axis(a, "a", 3, "a rotation vector theta*n"))


def _distance(p: FloatArray, q: FloatArray) -> FloatArray:
    r = _multiply(p, q * _CONJ)
    return 2.0 * np.arctan2(np.linalg.norm(r[..., 1:], axis=-1), np.abs(r[..., 0]))


def quaternion_distance(p: ArrayLike, q: ArrayLike) -> FloatArray:
    """Rotation angle between orientations ``p`` and ``q`` [rad], in ``[0, pi]``.

    Equal to ``d(R(p), R(q))`` of A.16 and invariant to the sign of either quaternion.

    Parameters
    ----------
    p, q : array-like, shape (..., 4)
        Unit quaternions; leading axes broadcast.

    Returns
    -------
    ndarray, shape (...)
    """
    return _distance(check_quaternion(p, "p"), check_quaternion(q, "q"))


def _pick_closest(q: FloatArray, ref: FloatArray) -> FloatArray:
    return np.where((np.sum(q * ref, axis=-1) < 0.0)[..., None], -q, q)


def pick_closest_quaternion(q: ArrayLike, ref: ArrayLike) -> FloatArray:
    """Return ``q`` or ``-q``, whichever is nearer to ``ref`` on the unit sphere.

    Parameters
    ----------
    q, ref : array-like, shape (..., 4)
        Unit quaternions; leading axes broadcast.

    Returns
    -------
    ndarray, shape (..., 4)
        Same orientation as ``q`` with ``q . ref >= 0``.
    """
    return _pick_closest(check_quaternion(q), check_quaternion(ref, "ref"))


def _make_continuous(qs: FloatArray) -> FloatArray:
    if qs.shape[0] < 2:
        return qs.copy()
    flips = np.where(np.einsum("ij,ij->i", qs[1:], qs[:-1]) < 0.0, -1.0, 1.0)
    signs = np.concatenate([[1.0], np.cumprod(flips)])
    return qs * signs[:, None]


def make_quaternions_continuous(qs: ArrayLike) -> FloatArray:
    """Flip signs along a sequence so consecutive quaternions have non-negative dot product.

    Parameters
    ----------
    qs : array-like, shape (K, 4)
        Unit quaternions sampled along a motion.

    Returns
    -------
    ndarray, shape (K, 4)
        The same orientations without sign jumps; the first quaternion is kept.
    """
    return _make_continuous(check_quaternion(qs, "qs", ndim=2))


def random_quaternion(rng: np.random.Generator, n: int | None = None) -> FloatArray:
    """Uniformly distributed random unit quaternion(s).

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of randomness.
    n : int or None, optional
        Number of samples; ``None`` returns a single quaternion.

    Returns
    -------
    ndarray, shape (4,) or (n, 4)
    """
    q = rng.standard_normal((4,) if n is None else (n, 4))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def _slerp_setup(q0: FloatArray, q1: FloatArray) -> tuple[FloatArray, float, float]:
    """Shortest-path end point, half angle theta (A.32) and theta / sin(theta)."""
    if float(q0 @ q1) < 0.0:
        q1 = -q1  # A.32: replace q_f with -q_f so that v >= 0
    rel = _multiply(q1, q0 * _CONJ)
    theta = float(np.arctan2(np.linalg.norm(rel[1:]), rel[0]))  # in [0, pi/2]
    return q1, theta, float(1.0 / np.sinc(theta / np.pi))


def _slerp_weights(s: FloatArray, theta: float, t_over_sin: float
                   ) -> tuple[FloatArray, FloatArray]:
    # sin(x theta)/sin(theta) = x sinc(x theta/pi) * theta/sin(theta): continuous at theta = 0,
    # where it reduces to linear interpolation (the "tiny theta" fallback, without a branch).
    w0 = (1.0 - s) * np.sinc((1.0 - s) * theta / np.pi) * t_over_sin
    w1 = s * np.sinc(s * theta / np.pi) * t_over_sin
    return w0, w1


def _slerp(q0: FloatArray, q1: FloatArray, s: FloatArray) -> FloatArray:
    q1, theta, t_over_sin = _slerp_setup(q0, q1)
    w0, w1 = _slerp_weights(s, theta, t_over_sin)
    q = w0[..., None] * q0 + w1[..., None] * q1
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def _slerp_angular_velocity(q0: FloatArray, q1: FloatArray, s: FloatArray, sd: FloatArray
                            ) -> FloatArray:
    q1, theta, t_over_sin = _slerp_setup(q0, q1)
    w0, w1 = _slerp_weights(s, theta, t_over_sin)
    q = w0[..., None] * q0 + w1[..., None] * q1                      # (A.29)
    wd0 = -np.cos((1.0 - s) * theta) * sd * t_over_sin               # (A.36)
    wd1 = np.cos(s * theta) * sd * t_over_sin                        # (A.37)
    qd = wd0[..., None] * q0 + wd1[..., None] * q1                   # (A.35)
    return 2.0 * _multiply(qd, q * _CONJ)[..., 1:]                   # (A.34)


def _check_progress(s: ArrayLike, name: str) -> FloatArray:
    arr = _as_float(s, name)
    if arr.ndim > 1:
        raise ShapeError(f"Expected {name} as a number or shape (n,), got an array of shape "
                         f"{arr.shape}")
    return check_finite(arr, name)


def slerp(q0: ArrayLike, q1: ArrayLike, s: ArrayLike) -> FloatArray:
    """Spherical linear interpolation along the shortest path (A.29-A.32).

    Parameters
    ----------
    q0, q1 : array-like, shape (4,)
        Start and end orientation, unit quaternions ``[w, x, y, z]``.
    s : float or array-like, shape (n,)
        Path parameter; 0 gives ``q0``, 1 gives ``q1`` or ``-q1`` (whichever is nearer to
        ``q0``, A.32). Values outside [0, 1] extrapolate along the same great circle.

    Returns
    -------
    ndarray, shape (4,) or (n, 4)
        Unit quaternions, continuous in ``s`` and starting exactly at ``q0``.
    """
    return _slerp(check_quaternion(q0, "q0", ndim=1), check_quaternion(q1, "q1", ndim=1),
                  _check_progress(s, "s"))


def slerp_angular_velocity(q0: ArrayLike, q1: ArrayLike, s: ArrayLike, sd: ArrayLike
                           ) -> FloatArray:
    """Angular velocity ``omega = 2 qdot * q*`` of a SLERP path (A.34-A.37), world frame.

    Parameters
    ----------
    q0, q1 : array-like, shape (4,)
        Start and end orientation as in :func:`slerp`.
    s : float or array-like, shape (n,)
        Path parameter at the samples.
    sd : float or array-like, shape (n,)
        Its time derivative ``ds/dt`` [1/s]; broadcast against ``s``.

    Returns
    -------
    ndarray, shape (3,) or (n, 3)
        Angular velocity [rad/s] in the frame the quaternions are expressed in. It always
        equals ``sd * log(q1 q0*)``: a constant axis scaled by the path rate.
    """
    s_arr = _check_progress(s, "s")
    sd_arr = _check_progress(sd, "sd")
    try:
        s_arr, sd_arr = np.broadcast_arrays(s_arr, sd_arr)
    except ValueError:
        raise ShapeError(f"Expected s and sd of equal length, got shapes {s_arr.shape} and "
                         f"{sd_arr.shape}") from None
    return _slerp_angular_velocity(check_quaternion(q0, "q0", ndim=1),
                                   check_quaternion(q1, "q1", ndim=1), s_arr, sd_arr)
