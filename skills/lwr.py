"""Locally weighted regression over demonstration queries (3.65)-(3.69) and the taught region.

Given ``n`` demonstrations with query points ``Q`` (n, m) (e.g. the 2-D reaching target on a
table) and per-demonstration parameters ``Y`` (n, p) (flattened forcing-term weights, length,
goal, speed weights), :func:`lwr_predict` maps a new query ``q`` (m,) to parameters (p,).

Kernel and distance
-------------------
The tricube kernel ``K(d) = (1 - |d/h|^3)^3`` for ``|d/h| < 1`` and 0 otherwise (3.66) weights
each demonstration by the Euclidean distance between its query and ``q``. Query coordinates
are first divided by a per-dimension ``query_scale``; by default the standard deviation of
the demonstration queries in each dimension (1 where it is 0), so that a query made of metres
and radians mixes sensibly. A fixed ``bandwidth`` is therefore measured in scaled units. The
default adaptive bandwidth is ``h = (1 + 1e-3) d_k``, just beyond the distance to the k-th
nearest demonstration (``n_neighbors``; default ``2 (m + 1)``, capped at ``n``), so the k-th
neighbour lies inside the support with weight ~0, as in Cleveland's LOESS.

Methods
-------
``"average"`` is the thesis's estimator. For a regressor matrix ``A`` (3.43) shared by all
demonstrations (all primitives use the same basis on the same phase grid) the normal equations
of (3.65) are

    sum_n K_n A^T A b = sum_n K_n A^T f_n   =>   b = (A^T A)^-1 A^T (sum_n K_n f_n / sum_n K_n)
                                                   = sum_n K_n b_n / sum_n K_n,

with ``b_n = (A^T A)^-1 A^T f_n`` the least-squares weights of demonstration n alone, because
``b_n`` is linear in ``f_n`` (the same holds with a ridge term, ``(A^T A + lambda I)^-1``). So
(3.65) and (3.69) are exactly the kernel-weighted average of the per-demonstration weights,
the same formula as (3.68) for ``L`` and ``g``; that is what we compute. (If ``A`` differed per
demonstration, (3.65) would be the weighted normal-equation solve
``(sum K_n A_n^T A_n)^-1 sum K_n A_n^T f_n``; our primitives are fitted one by one, so the
per-demonstration weights are what we have.)

``"linear"`` fits ``y ~ a + B (q_n - q_bar)`` by weighted least squares with the same kernel
weights and returns ``a + B (q - q_bar)``. It reproduces any affine function of the query
exactly and removes the first-order bias of the average on a non-uniform neighbourhood. A
rank-deficient neighbourhood (fewer than ``m + 1`` weighted neighbours, or neighbours on a
line in 2-D) is solved with a truncated pseudo-inverse: directions in which the weighted
neighbours spread less than ``1e-6`` of the bandwidth are dropped, so the fit is linear within
their affine hull and constant across it; a single weighted neighbour gives the average.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import ConvexHull, QhullError

from .errors import OutOfRegionError, ShapeError, TooFewSamplesError
from .validation import check_array, check_count, check_option, check_positive, check_vector

FloatArray = NDArray[np.float64]
Method = Literal["average", "linear"]
METHODS: tuple[str, ...] = ("average", "linear")

_BANDWIDTH_MARGIN = 1.0 + 1e-3
_RCOND = 1e-6


def tricube(d: ArrayLike, h: float = 1.0) -> FloatArray:
    """Tricube kernel ``(1 - |d/h|^3)^3`` inside ``|d/h| < 1``, else 0 (3.66).

    Parameters
    ----------
    d : array-like, any shape
        Distances (any sign; the kernel is even).
    h : float
        Bandwidth, > 0.

    Returns
    -------
    ndarray, same shape as ``d``
        Weights in [0, 1]; 1 at ``d = 0``.
    """
    u = np.minimum(np.abs(np.asarray(d, dtype=np.float64)) / h, 1.0)
    return (1.0 - u**3) ** 3


def default_n_neighbors(n: int, m: int) -> int:
    """Default neighbourhood size ``min(n, 2 (m + 1))``: enough for a well-posed local fit."""
    return min(n, 2 * (m + 1))


def query_scale_from_queries(queries: FloatArray) -> FloatArray:
    """Per-dimension standard deviation of the demo queries (n, m), 1 where it is 0; (m,)."""
    std = queries.std(axis=0)
    return np.where(std > 0.0, std, 1.0)


def _nearest_text(queries: FloatArray, q: FloatArray, n_nearest: int = 3) -> str:
    d = np.linalg.norm(queries - q, axis=1)
    order = np.argsort(d, kind="stable")[:n_nearest]
    # Operators count demonstrations from 1, as the console lists them.
    parts = [f"#{int(i) + 1} at {np.round(queries[i], 6).tolist()} (distance {d[i]:.6g})"
             for i in order]
    return "; ".join(parts)


def _check_inputs(queries: ArrayLike, values: ArrayLike) -> tuple[FloatArray, FloatArray]:
    Q = check_array(queries, "queries", 2)
    Y = check_array(values, "values", 2)
    if Y.shape[0] != Q.shape[0]:
        raise ShapeError(f"Expected one row of values per query ({Q.shape[0]} rows), "
                         f"got values of shape {Y.shape}")
    if Q.shape[0] < 1:
        raise TooFewSamplesError("Expected at least one demonstration query, got 0")
    return Q, Y


def _lwr_core(Q: FloatArray, Y: FloatArray, Qq: FloatArray, method: str,
              bandwidth: float | None, k: int, exclude_self: bool) -> FloatArray:
    """Batched LWR in scaled query coordinates; ``Qq`` (nq, m) -> (nq, p). Trusts its input.

    With ``exclude_self`` query i leaves demonstration i out (``Qq`` must equal ``Q``).
    """
    D = np.linalg.norm(Qq[:, None, :] - Q[None, :, :], axis=2)  # (nq, n)
    if exclude_self:
        np.fill_diagonal(D, np.inf)
    if bandwidth is None:
        h = np.partition(D, k - 1, axis=1)[:, k - 1] * _BANDWIDTH_MARGIN
    else:
        h = np.full(D.shape[0], bandwidth)
    with np.errstate(divide="ignore", invalid="ignore"):
        W = np.where(h[:, None] > 0.0, tricube(D / np.where(h > 0.0, h, 1.0)[:, None]),
                     (D == 0.0).astype(np.float64))
    wsum = W.sum(axis=1)
    if np.any(wsum <= 0.0):
        i = int(np.argmax(wsum <= 0.0))
        raise OutOfRegionError(
            f"Expected at least one demonstration within bandwidth {bandwidth} (scaled units) "
            f"of query {np.round(Qq[i], 6).tolist()} (scaled), got none; use a larger bandwidth "
            f"or the adaptive one (bandwidth=None)")
    if method == "average":
        return (W @ Y) / wsum[:, None]
    # Gather the neighbours with positive weight, padded to the largest count.
    n_pos = int((W > 0.0).sum(axis=1).max())
    idx = np.argsort(-W, axis=1, kind="stable")[:, :n_pos]  # (nq, kk)
    w = np.take_along_axis(W, idx, axis=1)
    wn = w / wsum[:, None]
    Qn, Yn = Q[idx], Y[idx]  # (nq, kk, m), (nq, kk, p)
    q_bar = np.einsum("ik,ikm->im", wn, Qn)
    y_bar = np.einsum("ik,ikp->ip", wn, Yn)
    sw = np.sqrt(wn)[:, :, None]
    A = sw * (Qn - q_bar[:, None, :])
    U, s, Vt = np.linalg.svd(A, full_matrices=False)  # s: (nq, r)
    tol = _RCOND * np.maximum(s[:, :1], h[:, None])
    s_inv = np.where(s > tol, 1.0 / np.where(s > 0.0, s, 1.0), 0.0)
    Bw = sw * (Yn - y_bar[:, None, :])  # (nq, kk, p)
    UtB = np.einsum("ikr,ikp->irp", U, Bw) * s_inv[:, :, None]
    coef = np.einsum("irm,irp->imp", Vt, UtB)  # (nq, m, p)
    return y_bar + np.einsum("im,imp->ip", Qq - q_bar, coef)


def _prepare(Q: FloatArray, method: str, bandwidth: float | None, n_neighbors: int | None,
             query_scale: ArrayLike | None, n_available: int
             ) -> tuple[FloatArray, float | None, int]:
    check_option(method, "method", METHODS)
    m = Q.shape[1]
    scale = (query_scale_from_queries(Q) if query_scale is None
             else check_vector(query_scale, "query_scale", m))
    if np.any(scale <= 0.0):
        raise ShapeError(f"Expected a positive query_scale, got {scale.tolist()}")
    h = None if bandwidth is None else check_positive(bandwidth, "bandwidth")
    k = (default_n_neighbors(n_available, m) if n_neighbors is None
         else min(check_count(n_neighbors, "n_neighbors"), n_available))
    return scale, h, k


def lwr_predict_many(queries: ArrayLike, values: ArrayLike, new_queries: ArrayLike, *,
                     method: Method = "linear", bandwidth: float | None = None,
                     n_neighbors: int | None = None, query_scale: ArrayLike | None = None
                     ) -> FloatArray:
    """Locally weighted regression at several queries at once.

    Parameters
    ----------
    queries : array-like, shape (n, m)
        Demonstration queries ``q_n`` (3.63).
    values : array-like, shape (n, p)
        Parameters of each demonstration (one row per query).
    new_queries : array-like, shape (nq, m)
        Queries to predict at.
    method : {"average", "linear"}
        Locally weighted average (3.65), (3.68), (3.69) or locally weighted linear fit; see
        the module docstring.
    bandwidth : float or None
        Fixed kernel bandwidth ``h`` (3.66) in scaled query units, or None for the adaptive
        bandwidth just beyond the ``n_neighbors``-th nearest demonstration.
    n_neighbors : int or None
        Neighbourhood size of the adaptive bandwidth; default ``2 (m + 1)``, capped at n.
    query_scale : array-like, shape (m,), or None
        Divisor of each query dimension before distances are taken; default: the std of
        ``queries`` per dimension.

    Returns
    -------
    ndarray, shape (nq, p)
    """
    Q, Y = _check_inputs(queries, values)
    Qq = check_array(new_queries, "new_queries", 2, (None, Q.shape[1]))
    scale, h, k = _prepare(Q, method, bandwidth, n_neighbors, query_scale, Q.shape[0])
    return _lwr_core(Q / scale, Y, Qq / scale, method, h, k, exclude_self=False)


def lwr_predict(queries: ArrayLike, values: ArrayLike, q: ArrayLike, *,
                method: Method = "linear", bandwidth: float | None = None,
                n_neighbors: int | None = None, query_scale: ArrayLike | None = None
                ) -> FloatArray:
    """Locally weighted regression at one query ``q`` (m,); returns (p,).

    See :func:`lwr_predict_many` for the parameters.
    """
    Q, _ = _check_inputs(queries, values)
    qq = check_vector(q, "q", Q.shape[1])
    return lwr_predict_many(queries, values, qq[None, :], method=method, bandwidth=bandwidth,
                            n_neighbors=n_neighbors, query_scale=query_scale)[0]


def lwr_leave_one_out(queries: ArrayLike, values: ArrayLike, *, method: Method = "linear",
                      bandwidth: float | None = None, n_neighbors: int | None = None,
                      query_scale: ArrayLike | None = None) -> FloatArray:
    """Predict each demonstration from all the others (leave-one-out), shape (n, p).

    Row i is the prediction at ``queries[i]`` with demonstration i removed. ``n_neighbors``
    is capped at ``n - 1``; the default query scale is taken from all n queries.
    """
    Q, Y = _check_inputs(queries, values)
    if Q.shape[0] < 2:
        raise TooFewSamplesError(f"Expected at least 2 demonstrations for leave-one-out, "
                                 f"got {Q.shape[0]}")
    scale, h, k = _prepare(Q, method, bandwidth, n_neighbors, query_scale, Q.shape[0] - 1)
    Qs = Q / scale
    return _lwr_core(Qs, Y, Qs, method, h, k, exclude_self=True)


class TaughtRegion:
    """Region of query space covered by the demonstrations: where generalisation is trusted.

    The region is the convex hull of the demonstration queries, computed in their affine hull:
    the queries are centred and divided by their largest coordinate range, their affine rank
    ``r`` is found by SVD (relative threshold 1e-7), and a query must lie within ``rtol`` of
    that affine subspace and then inside the hull there: an interval for ``r = 1``, a
    :class:`scipy.spatial.ConvexHull` (half-space test, tolerance ``rtol`` in distance) for
    ``r >= 2``, a single point for ``r = 0``. So collinear 2-D queries give a segment, and
    ``m = 1`` gives ``[min, max]``. Should Qhull still fail, the per-axis bounds within the
    affine subspace are used. Tolerances are relative to the largest coordinate range.

    Parameters
    ----------
    queries : array-like, shape (n, m)
        Demonstration queries, n >= 1.
    rtol : float
        Relative tolerance, default 1e-6.
    """

    def __init__(self, queries: ArrayLike, *, rtol: float = 1e-6) -> None:
        Q = check_array(queries, "queries", 2)
        if Q.shape[0] < 1:
            raise TooFewSamplesError("Expected at least one demonstration query, got 0")
        self.queries_ = Q
        self.rtol = check_positive(rtol, "rtol")
        self.centre_ = Q.mean(axis=0)
        ptp = float(np.ptp(Q, axis=0).max())
        self.scale_ = ptp if ptp > 0.0 else 1.0
        X = (Q - self.centre_) / self.scale_
        _, s, Vt = np.linalg.svd(X, full_matrices=False)
        r = int(np.sum(s > 1e-7 * max(float(s[0]) if s.size else 0.0, 1e-300)))
        self.basis_ = Vt[:r].T  # (m, r)
        Z = X @ self.basis_
        self.off_tol_ = self.rtol + float(np.linalg.norm(X - Z @ self.basis_.T, axis=1).max())
        self.rank_ = r
        self.kind_: Literal["point", "interval", "hull", "bounds"] = (
            "point" if r == 0 else "interval" if r == 1 else "hull")
        self._lo = Z.min(axis=0) if r else np.zeros(0)
        self._hi = Z.max(axis=0) if r else np.zeros(0)
        self._equations: FloatArray | None = None
        if r >= 2:
            try:
                self._equations = ConvexHull(Z).equations  # rows [normal, offset], unit normals
            except QhullError:
                self.kind_ = "bounds"

    def _reduced(self, q: FloatArray) -> tuple[FloatArray, float]:
        x = (q - self.centre_) / self.scale_
        z = x @ self.basis_
        return z, float(np.linalg.norm(x - self.basis_ @ z))

    def contains(self, q: ArrayLike) -> bool:
        """True when query ``q`` (m,) lies in the taught region (within the tolerance)."""
        qq = check_vector(q, "q", self.queries_.shape[1])
        z, off = self._reduced(qq)
        if off > self.off_tol_:
            return False
        if self._equations is not None:
            return bool(np.all(self._equations[:, :-1] @ z + self._equations[:, -1]
                               <= self.rtol))
        return bool(np.all(z >= self._lo - self.rtol) and np.all(z <= self._hi + self.rtol))

    def nearest(self, q: ArrayLike, n_nearest: int = 3) -> tuple[NDArray[np.intp], FloatArray]:
        """Indices (k,) and Euclidean distances (k,) of the demonstrations nearest to ``q``."""
        qq = check_vector(q, "q", self.queries_.shape[1])
        d = np.linalg.norm(self.queries_ - qq, axis=1)
        order = np.argsort(d, kind="stable")[:n_nearest]
        return order, d[order]

    def check(self, q: ArrayLike) -> None:
        """Raise :class:`OutOfRegionError` naming the nearest demonstrations if ``q`` is outside."""
        if not self.contains(q):
            qq = np.asarray(q, dtype=np.float64)
            raise OutOfRegionError(
                f"Query q = {np.round(qq, 6).tolist()} lies outside the taught region "
                f"({self.kind_} of {self.queries_.shape[0]} demonstration queries); expected "
                f"a query inside it. Nearest demonstrations (numbered from 1): "
                f"{_nearest_text(self.queries_, qq)}. Teach a demonstration near this query "
                f"or choose a query inside the region")
