"""A family of demonstrations of one skill, generalised over query points (3.3.5).

Each demonstration ``(t_n, y_n)`` with query ``q_n`` (3.63) is fitted as its own primitive.
:meth:`SkillFamily.generalize` maps a new query ``q`` to a new primitive (3.64) by locally
weighted regression (:mod:`skills.lwr`) of the primitives' parameters:

* AL-DMP: path weights ``w`` (3.65), length ``L`` and goal ``g`` (3.67)-(3.68), start ``y0``,
  speed weights ``v`` (3.69), the initial unit tangent ``start_tangent_`` (renormalised after
  regression) and the demonstrated duration (informative only);
* DMP: weights ``w``, goal ``g``, start ``y0`` and duration ``tau``.

With ``method="average"`` this is the thesis's estimator exactly (the kernel-weighted average
of per-demonstration least-squares weights equals the solution of (3.65) and (3.69), see
:mod:`skills.lwr`). ``method="linear"`` (the default) fits a locally weighted linear model
instead; on a synthetic reaching family it generalises markedly better (see the benchmarks).
Positive scalars (``L``, ``tau``) must stay positive: should the linear fit give a
non-positive value (only possible on a badly shaped neighbourhood), that value falls back to
the weighted average, a convex combination of positive values; likewise the speed weights
when the linear fit's speed profile has no positive peak (reproductions floor the speed at a
fraction of its peak, see :mod:`skills.speed_profile`).

A query outside the convex hull of the demonstration queries raises
:class:`~skills.errors.OutOfRegionError` naming the nearest demonstrations
(:class:`skills.lwr.TaughtRegion`): extrapolation never returns a silently wrong motion.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .aldmp import ALDMP
from .dmp import DMP
from .errors import ShapeError, SkillsError, TooFewSamplesError
from .lwr import METHODS, Method, TaughtRegion, lwr_predict
from .pauses import standstill_removal
from .validation import check_array, check_count, check_option, check_trajectory

FloatArray = NDArray[np.float64]
Kind = Literal["aldmp", "dmp"]
Primitive = ALDMP | DMP
KINDS: tuple[str, ...] = ("aldmp", "dmp")
FamilyPauses = Literal["refuse", "remove"]
FAMILY_PAUSES: tuple[str, ...] = ("refuse", "remove")
_SHARED = ("alpha_z", "beta_z", "alpha_x", "scaling")
#: Phases at which the peak of a generalised speed profile is checked.
_SPEED_CHECK_PHASES = 200


def _parameters(prim: Primitive) -> FloatArray:
    """Flat parameter vector that LWR generalises, see :func:`_split`."""
    if isinstance(prim, ALDMP):
        return np.concatenate([prim.weights_.ravel(), prim.speed_weights_, [prim.length_],
                               prim.start_tangent_, prim.goal_, prim.start_,
                               [prim.duration_]])
    return np.concatenate([prim.weights_.ravel(), prim.goal_, prim.start_, [prim.duration_]])


def _split(p: FloatArray, kind: str, n_weights: int, n_dims: int, n_speed: int
           ) -> dict[str, Any]:
    nw = n_weights * n_dims
    out: dict[str, Any] = {"weights": p[:nw].reshape(n_weights, n_dims)}
    i = nw
    if kind == "aldmp":
        out["speed_weights"] = p[i:i + n_speed]
        i += n_speed
        out["length"] = float(p[i])
        out["start_tangent"] = p[i + 1:i + 1 + n_dims]
        i += 1 + n_dims
    out["goal"] = p[i:i + n_dims]
    out["start"] = p[i + n_dims:i + 2 * n_dims]
    out["duration"] = float(p[i + 2 * n_dims])
    return out


class SkillFamily:
    """Primitives fitted to demonstrations with query points, generalised by LWR (3.63)-(3.69).

    Build with :meth:`fit` from demonstrations, or directly from fitted primitives.

    Parameters
    ----------
    primitives : sequence of ALDMP or sequence of DMP
        One fitted primitive per demonstration, all of one class and with equal ``n_weights``,
        ``n_dims`` (and ``n_speed_weights``), ``alpha_z``, ``beta_z``, ``alpha_x``, ``scaling``.
    queries : array-like, shape (n, m)
        Query point of each primitive, finite; n >= 2.
    method : {"linear", "average"}
        LWR estimator, see :mod:`skills.lwr`.
    n_neighbors : int or None
        Neighbourhood size of the adaptive tricube bandwidth; default ``2 (m + 1)``.
    bandwidth : float or None
        Fixed bandwidth in scaled query units instead of the adaptive one.
    query_scale : array-like, shape (m,), or None
        Per-dimension divisor of the queries; default their std.
    demos : sequence of (t, y) or None
        The demonstrations the primitives came from, kept for :meth:`to_dict`.
    fit_options : dict or None
        Options the primitives were fitted with (kept for :meth:`to_dict`).

    Attributes
    ----------
    primitives_ : list of ALDMP or DMP
    queries_ : ndarray, shape (n, m)
    kind : {"aldmp", "dmp"}
    region_ : TaughtRegion
    """

    def __init__(self, primitives: Sequence[Primitive], queries: ArrayLike, *,
                 method: Method = "linear", n_neighbors: int | None = None,
                 bandwidth: float | None = None, query_scale: ArrayLike | None = None,
                 demos: Sequence[tuple[FloatArray, FloatArray]] | None = None,
                 fit_options: dict[str, Any] | None = None) -> None:
        prims: list[Primitive] = list(primitives)
        Q = check_array(queries, "queries", 2)
        if len(prims) < 2:
            raise TooFewSamplesError(f"Expected at least 2 demonstrations in a skill family, "
                                     f"got {len(prims)}")
        if Q.shape[0] != len(prims):
            raise ShapeError(f"Expected one query per demonstration ({len(prims)}), got "
                             f"queries of shape {Q.shape}")
        if all(isinstance(p, ALDMP) for p in prims):
            self.kind: Kind = "aldmp"
        elif all(isinstance(p, DMP) for p in prims):
            self.kind = "dmp"
        else:
            names = sorted({type(p).__name__ for p in prims})
            raise SkillsError(f"Expected primitives all of class ALDMP or all DMP, got {names}")
        first = prims[0]
        for i, p in enumerate(prims[1:], start=1):
            for attr in ("n_weights", "n_dims", *_SHARED) + (
                    ("n_speed_weights",) if self.kind == "aldmp" else ()):
                if getattr(p, attr) != getattr(first, attr):
                    raise ShapeError(
                        f"Expected every primitive to have {attr} = {getattr(first, attr)!r} "
                        f"like primitive 0, got {getattr(p, attr)!r} in primitive {i}")
        self.method: Method = check_option(method, "method", METHODS)  # type: ignore[assignment]
        self.n_neighbors = n_neighbors
        self.bandwidth = bandwidth
        self.query_scale = None if query_scale is None else \
            np.asarray(query_scale, dtype=np.float64)
        self.primitives_ = prims
        self.queries_ = Q
        self.region_ = TaughtRegion(Q)
        self.demos_ = None if demos is None else [
            (np.asarray(t, dtype=np.float64), np.asarray(y, dtype=np.float64)) for t, y in demos]
        self.fit_options = dict(fit_options or {})
        self._params = np.vstack([_parameters(p) for p in prims])
        # Validate the LWR options once, here, by a prediction at a demonstration query.
        lwr_predict(Q, self._params[:, :1], Q[0], method=self.method, bandwidth=bandwidth,
                    n_neighbors=n_neighbors, query_scale=self.query_scale)

    @classmethod
    def fit(cls, demos: Sequence[tuple[ArrayLike, ArrayLike]], queries: ArrayLike,
            kind: Kind = "aldmp", n_weights: int = 20, n_speed_weights: int = 20, *,
            method: Method = "linear", n_neighbors: int | None = None,
            bandwidth: float | None = None, query_scale: ArrayLike | None = None,
            pauses: FamilyPauses = "refuse", **options: Any) -> SkillFamily:
        """Fit one primitive per demonstration and build the family.

        Parameters
        ----------
        demos : sequence of (t, y)
            Demonstrations: ``t`` (K_n,) strictly increasing [s], ``y`` (K_n, d) with the same
            d for all; at least 2.
        queries : array-like, shape (n, m)
            Query ``q_n`` of each demonstration (3.63), finite.
        kind : {"aldmp", "dmp"}
            Primitive to fit.
        n_weights, n_speed_weights : int
            Kernels per dimension for the path (both kinds) and the speed (AL-DMP only).
        method, n_neighbors, bandwidth, query_scale
            LWR options, see :class:`SkillFamily`.
        pauses : {"refuse", "remove"}
            Pauses inside a demonstration (:mod:`skills.pauses`): "refuse" (default) fits the
            samples as recorded (an AL-DMP then refuses one that stops inside); "remove" cuts
            the standstills out of each demonstration first
            (:func:`skills.pauses.remove_standstills`), for both kinds. "split" does not
            apply: one demonstration is one member of the family.
        **options
            Passed to :meth:`ALDMP.fit` or :meth:`DMP.fit` (``alpha_z``, ``scaling``, ...).
        """
        check_option(kind, "kind", KINDS)
        check_option(pauses, "pauses", FAMILY_PAUSES)
        demo_list = list(demos)
        Q = check_array(queries, "queries", 2)
        if len(demo_list) < 2:
            raise TooFewSamplesError(f"Expected at least 2 demonstrations in a skill family, "
                                     f"got {len(demo_list)}")
        if Q.shape[0] != len(demo_list):
            raise ShapeError(f"Expected one query per demonstration ({len(demo_list)}), got "
                             f"queries of shape {Q.shape}")
        clean: list[tuple[FloatArray, FloatArray]] = []
        for i, demo in enumerate(demo_list):
            if not isinstance(demo, tuple | list) or len(demo) != 2:
                raise ShapeError(f"Expected demonstration {i} as a pair (t, y), got "
                                 f"{type(demo).__name__}")
            try:
                t, y = check_trajectory(demo[0], demo[1])
                if pauses == "remove":
                    idx, t = standstill_removal(t, y)
                    y = y[idx]
            except SkillsError as exc:
                raise type(exc)(f"In demonstration {i}: {exc}") from exc
            if clean and y.shape[1] != clean[0][1].shape[1]:
                raise ShapeError(f"Expected every demonstration with n_dims = "
                                 f"{clean[0][1].shape[1]} like demonstration 0, got "
                                 f"{y.shape[1]} in demonstration {i}")
            clean.append((t, y))
        fit_options: dict[str, Any] = {"n_weights": n_weights, **options}
        if kind == "aldmp":
            fit_options["n_speed_weights"] = n_speed_weights
        prims = [cls._fit_one(kind, t, y, i, fit_options) for i, (t, y) in enumerate(clean)]
        return cls(prims, Q, method=method, n_neighbors=n_neighbors, bandwidth=bandwidth,
                   query_scale=query_scale, demos=clean, fit_options=fit_options)

    @staticmethod
    def _fit_one(kind: str, t: FloatArray, y: FloatArray, i: int, options: dict[str, Any]
                 ) -> Primitive:
        try:
            if kind == "aldmp":
                return ALDMP.fit(t, y, **options)
            return DMP.fit(t, y, **options)
        except SkillsError as exc:
            raise type(exc)(f"In demonstration {i}: {exc}") from exc

    @property
    def n_demos(self) -> int:
        """Number of demonstrations n."""
        return len(self.primitives_)

    def _predict(self, q: FloatArray, method: str) -> FloatArray:
        return lwr_predict(self.queries_, self._params, q, method=method,  # type: ignore[arg-type]
                           bandwidth=self.bandwidth, n_neighbors=self.n_neighbors,
                           query_scale=self.query_scale)

    def generalize(self, q: ArrayLike) -> Primitive:
        """The primitive for query ``q`` (m,) (3.64).

        Raises
        ------
        OutOfRegionError
            When ``q`` lies outside the taught region; the message names the nearest
            demonstrations.
        """
        self.region_.check(q)
        qq = np.asarray(q, dtype=np.float64)
        first = self.primitives_[0]
        n_speed = first.n_speed_weights if isinstance(first, ALDMP) else 0
        p = _split(self._predict(qq, self.method), self.kind, first.n_weights, first.n_dims,
                   n_speed)
        avg: dict[str, Any] | None = None
        if self.method != "average":
            avg = _split(self._predict(qq, "average"), self.kind, first.n_weights,
                         first.n_dims, n_speed)
            for key in ("length", "duration"):
                if key in p and p[key] <= 0.0:
                    p[key] = avg[key]
        shared = {k: getattr(first, k) for k in _SHARED}
        if self.kind == "dmp":
            return DMP(p["weights"], p["start"], p["goal"], p["duration"], **shared)
        tangent = p["start_tangent"]
        norm = float(np.linalg.norm(tangent))
        prim = ALDMP(p["weights"], p["speed_weights"], p["length"], p["start"], p["goal"],
                     start_tangent=tangent / norm if norm > 0.0 else tangent,
                     duration=p["duration"], **shared)
        phases = np.linspace(np.exp(-first.alpha_x), 1.0, _SPEED_CHECK_PHASES)
        if avg is not None and np.max(prim.speed(phases)) <= 0.0:
            prim = ALDMP(p["weights"], avg["speed_weights"], p["length"], p["start"],
                         p["goal"], start_tangent=prim.start_tangent_, duration=p["duration"],
                         **shared)
        return prim

    def leave_one_out(self, index: int) -> Primitive:
        """Generalise at ``queries_[index]`` from all the other demonstrations (no refit).

        The protocol of thesis 4.3.2; raises :class:`OutOfRegionError` when the query lies
        outside the region taught by the others (a vertex of the hull, say).
        """
        i = check_count(index, "index", minimum=0)
        if i >= self.n_demos:
            raise ShapeError(f"Expected index < {self.n_demos} (number of demonstrations), "
                             f"got {i}")
        others = [p for j, p in enumerate(self.primitives_) if j != i]
        sub = SkillFamily(others, np.delete(self.queries_, i, axis=0), method=self.method,
                          n_neighbors=self.n_neighbors, bandwidth=self.bandwidth,
                          query_scale=self.query_scale)
        return sub.generalize(self.queries_[i])

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form, restored exactly by :meth:`from_dict`.

        It holds the fitted primitives' dicts (so loading does not refit), the queries, the
        LWR options, the fit options and, when known, the demonstrations as ``t``/``y`` lists.
        """
        return {
            "kind": "family",
            "primitive_kind": self.kind,
            "queries": self.queries_.tolist(),
            "method": self.method,
            "n_neighbors": self.n_neighbors,
            "bandwidth": self.bandwidth,
            "query_scale": None if self.query_scale is None else self.query_scale.tolist(),
            "fit_options": dict(self.fit_options),
            "demos": None if self.demos_ is None else [
                {"t": t.tolist(), "y": y.tolist()} for t, y in self.demos_],
            "primitives": [p.to_dict() for p in self.primitives_],
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SkillFamily:
        """Inverse of :meth:`to_dict`."""
        if not isinstance(d, dict) or d.get("kind") != "family":
            got = d.get("kind") if isinstance(d, dict) else type(d).__name__
            raise SkillsError(f"Expected a dict with kind 'family', got {got!r}")
        keys = ("primitive_kind", "queries", "method", "n_neighbors", "bandwidth",
                "query_scale", "fit_options", "demos", "primitives")
        missing = [k for k in keys if k not in d]
        if missing:
            raise SkillsError(f"Expected keys {list(keys)} in a family dict, missing {missing}")
        kind = check_option(d["primitive_kind"], "primitive_kind", KINDS)
        prims: list[Primitive] = [ALDMP.from_dict(p) if kind == "aldmp" else DMP.from_dict(p)
                                  for p in d["primitives"]]
        demos = None if d["demos"] is None else [
            (np.asarray(e["t"], dtype=np.float64), np.asarray(e["y"], dtype=np.float64))
            for e in d["demos"]]
        return cls(prims, d["queries"], method=d["method"], n_neighbors=d["n_neighbors"],
                   bandwidth=d["bandwidth"], query_scale=d["query_scale"], demos=demos,
                   fit_options=d["fit_options"])

    def __repr__(self) -> str:
        return (f"SkillFamily(kind={self.kind!r}, n_demos={self.n_demos}, "
                f"n_queries_dims={self.queries_.shape[1]}, method={self.method!r})")
