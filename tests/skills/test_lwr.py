"""Locally weighted regression (3.65)-(3.69) and the taught region."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from skills.errors import OutOfRegionError, ShapeError, TooFewSamplesError, UnknownOptionError
from skills.lwr import (
    Method,
    TaughtRegion,
    lwr_leave_one_out,
    lwr_predict,
    lwr_predict_many,
    query_scale_from_queries,
    tricube,
)

FAST = settings(max_examples=50, deadline=None)


def _grid_queries(rng: np.random.Generator, n_side: int = 6) -> np.ndarray:
    g = np.stack(np.meshgrid(np.linspace(0.4, 0.6, n_side), np.linspace(-0.2, 0.2, n_side)),
                 axis=-1).reshape(-1, 2)
    return g + rng.uniform(-0.005, 0.005, size=g.shape)


def _smooth(Q: np.ndarray) -> np.ndarray:
    return np.c_[np.sin(2 * Q[:, 0]) + Q[:, 1], np.cos(Q[:, 1]) * Q[:, 0],
                 Q[:, 0] ** 2 + Q[:, 1] ** 2]


# ---- kernel ---------------------------------------------------------------------------------

@FAST
@given(st.floats(-10, 10), st.floats(0.01, 10))
def test_tricube_is_even_bounded_and_compact(d: float, h: float) -> None:
    k = float(tricube(d, h))
    assert 0.0 <= k <= 1.0
    assert k == float(tricube(-d, h))
    if abs(d) >= h:
        assert k == 0.0
    else:
        assert k == pytest.approx((1 - abs(d / h) ** 3) ** 3)


@FAST
@given(st.floats(0.0, 0.99), st.floats(0.0, 0.99))
def test_tricube_decreases_with_distance(a: float, b: float) -> None:
    lo, hi = sorted((a, b))
    assert tricube(lo) >= tricube(hi)


def test_tricube_is_one_at_zero_and_smooth_at_the_edge() -> None:
    assert tricube(0.0) == 1.0
    # First and second derivatives vanish at |d| = h (3.66: continuous derivatives).
    e = 1e-4
    assert tricube(1.0 - e) < 1e-10


# ---- prediction -----------------------------------------------------------------------------

def test_average_equals_normal_equation_solution_of_3_65() -> None:
    # (3.65) with a shared regressor A: the weighted least-squares solution equals the
    # kernel-weighted average of per-demonstration least-squares weights.
    rng = np.random.default_rng(0)
    n, K, N = 12, 40, 5
    Q = rng.uniform(size=(n, 2))
    A = rng.normal(size=(K, N))
    F = rng.normal(size=(n, K))
    B = np.linalg.lstsq(A, F.T, rcond=None)[0].T  # per-demo weights (n, N)
    q = np.array([0.5, 0.5])
    b = lwr_predict(Q, B, q, method="average")
    # Reference: weights from the same kernel, then the stacked weighted normal equations.
    scale = query_scale_from_queries(Q)
    d = np.linalg.norm((Q - q) / scale, axis=1)
    h = np.sort(d)[5] * (1 + 1e-3)  # default k = 2 (m + 1) = 6
    k = tricube(d, h)
    lhs = sum(kn * A.T @ A for kn in k)
    rhs = sum(kn * A.T @ fn for kn, fn in zip(k, F, strict=True))
    np.testing.assert_allclose(b, np.linalg.solve(lhs, rhs), rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("method", ["average", "linear"])
def test_reproduces_a_demonstration_at_its_own_query(method: Method) -> None:
    rng = np.random.default_rng(1)
    Q = _grid_queries(rng)
    Y = _smooth(Q)
    pred = lwr_predict_many(Q, Y, Q, method=method)
    err = (np.abs(pred - Y) / np.ptp(Y, axis=0)).max()
    # The own demo has weight 1 at d = 0, but its 2 (m + 1) - 1 neighbours pull the average
    # towards them (measured 0.115 of the range at the grid's edge); the linear fit removes the
    # first-order part of that pull (measured 0.011).
    assert err < (0.15 if method == "average" else 0.015)


@pytest.mark.parametrize("n_neighbors", [None, 5, 10, 40])
def test_linear_reproduces_an_affine_function_exactly(n_neighbors: int | None) -> None:
    rng = np.random.default_rng(2)
    Q = rng.uniform(-1, 1, size=(40, 3))
    M = rng.normal(size=(3, 4))
    Y = 0.3 + Q @ M
    q = rng.uniform(-0.5, 0.5, size=(25, 3))
    np.testing.assert_allclose(lwr_predict_many(Q, Y, q, method="linear",
                                                n_neighbors=n_neighbors), 0.3 + q @ M,
                               atol=1e-10)
    loo = lwr_leave_one_out(Q, Y, method="linear", n_neighbors=n_neighbors)
    np.testing.assert_allclose(loo, Y, atol=1e-9)


def test_average_reproduces_a_constant_and_stays_in_the_hull_of_values() -> None:
    rng = np.random.default_rng(3)
    Q = rng.uniform(size=(30, 2))
    Y = rng.uniform(size=(30, 2))
    pred = lwr_predict_many(Q, Y, rng.uniform(0.2, 0.8, size=(20, 2)), method="average")
    assert np.all(pred >= Y.min(axis=0) - 1e-12)
    assert np.all(pred <= Y.max(axis=0) + 1e-12)
    np.testing.assert_allclose(lwr_predict(Q, np.ones((30, 1)), [0.5, 0.5], method="average"),
                               [1.0])


def test_linear_generalises_better_than_average_on_a_smooth_function() -> None:
    rng = np.random.default_rng(4)
    Q = _grid_queries(rng, 8)
    Y = _smooth(Q)
    e_avg = np.abs(lwr_leave_one_out(Q, Y, method="average") - Y).mean()
    e_lin = np.abs(lwr_leave_one_out(Q, Y, method="linear") - Y).mean()
    assert e_lin < 0.5 * e_avg


def test_degenerate_neighbourhood_is_fitted_in_its_affine_hull() -> None:
    # Queries on a line in 2-D: the slope across the line is undetermined; the fit is linear
    # along it and constant across.
    t = np.linspace(0, 1, 10)
    Q = np.c_[t, t]
    Y = (Q @ [1.0, 2.0])[:, None]
    assert lwr_predict(Q, Y, [0.55, 0.55])[0] == pytest.approx(1.65)
    assert lwr_predict(Q, Y, [0.55, 0.60])[0] == pytest.approx(3 * 0.575)
    # A single neighbour with weight gives the average (its own value).
    assert lwr_predict(Q, Y, Q[3], n_neighbors=1)[0] == pytest.approx(Y[3, 0])


def test_duplicate_queries_are_averaged() -> None:
    Q = np.array([[0.0], [0.0], [1.0], [1.0]])
    Y = np.array([[1.0], [3.0], [5.0], [7.0]])
    assert lwr_predict(Q, Y, [0.0], n_neighbors=2)[0] == pytest.approx(2.0)
    assert lwr_predict(Q, Y, [0.5])[0] == pytest.approx(4.0)


def test_fixed_bandwidth_and_query_scale() -> None:
    rng = np.random.default_rng(5)
    Q = rng.uniform(size=(30, 2))
    Y = _smooth(Q)
    a = lwr_predict(Q, Y, [0.5, 0.5], bandwidth=2.0)
    b = lwr_predict(Q * [1.0, 100.0], Y, [0.5, 50.0], bandwidth=2.0)
    np.testing.assert_allclose(a, b, rtol=1e-10)  # default scaling standardises units
    c = lwr_predict(Q * [1.0, 100.0], Y, [0.5, 50.0], bandwidth=0.5, query_scale=[1.0, 100.0])
    assert np.all(np.isfinite(c))
    with pytest.raises(OutOfRegionError, match="bandwidth"):
        lwr_predict(Q, Y, [5.0, 5.0], bandwidth=0.1)


def test_bad_input_raises_skills_errors() -> None:
    Q = np.zeros((4, 2))
    with pytest.raises(ShapeError, match="one row of values per query"):
        lwr_predict(Q, np.zeros((3, 1)), [0, 0])
    with pytest.raises(ShapeError, match=r"q with shape \(2\)"):
        lwr_predict(Q, np.zeros((4, 1)), [0, 0, 0])
    with pytest.raises(UnknownOptionError, match="'average', 'linear'"):
        lwr_predict(Q, np.zeros((4, 1)), [0, 0], method="cubic")  # type: ignore[arg-type]
    with pytest.raises(TooFewSamplesError):
        lwr_leave_one_out(Q[:1], np.zeros((1, 1)))
    with pytest.raises(ValueError, match="finite"):
        lwr_predict(Q, np.zeros((4, 1)), [np.nan, 0])


# ---- taught region --------------------------------------------------------------------------

def test_region_contains_demos_and_hull_points_but_not_outside() -> None:
    rng = np.random.default_rng(6)
    Q = rng.uniform(size=(30, 2))
    region = TaughtRegion(Q)
    assert region.kind_ == "hull"
    assert all(region.contains(q) for q in Q)
    # Convex combinations are inside.
    w = rng.dirichlet(np.ones(30), size=50)
    assert all(region.contains(q) for q in w @ Q)
    assert not region.contains([1.5, 0.5])
    assert not region.contains(Q.mean(axis=0) + [0.0, 2.0])


def test_out_of_region_error_names_the_nearest_demonstrations() -> None:
    Q = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0], [0.5, 0.5]])
    region = TaughtRegion(Q)
    with pytest.raises(OutOfRegionError) as info:
        region.check([1.2, 1.1])
    msg = str(info.value)
    assert "outside the taught region" in msg
    assert "[1.2, 1.1]" in msg
    assert "#4 at [1.0, 1.0] (distance 0.223607)" in msg
    assert msg.count("#") == 3
    region.check([0.5, 0.99])  # inside: no error


def test_region_in_one_dimension_is_the_interval() -> None:
    region = TaughtRegion(np.array([[0.2], [0.5], [0.9]]))
    assert region.kind_ == "interval"
    assert region.contains([0.2]) and region.contains([0.9]) and region.contains([0.6])
    assert not region.contains([0.95]) and not region.contains([0.1])


def test_degenerate_region_is_checked_within_its_affine_hull() -> None:
    t = np.linspace(0.0, 1.0, 7)
    Q = np.c_[t, 2 * t, 1 - t]  # a segment in 3-D
    region = TaughtRegion(Q)
    assert region.kind_ == "interval" and region.rank_ == 1
    assert region.contains([0.5, 1.0, 0.5])
    assert not region.contains([0.5, 1.01, 0.5])  # off the line
    assert not region.contains([1.1, 2.2, -0.1])  # on the line, beyond the end
    planar = TaughtRegion(np.c_[np.random.default_rng(7).uniform(size=(10, 2)), np.ones(10)])
    assert planar.kind_ == "hull" and planar.rank_ == 2
    assert not planar.contains([0.5, 0.5, 1.1])
    single = TaughtRegion(np.ones((3, 2)))
    assert single.kind_ == "point" and single.contains([1, 1]) and not single.contains([1, 1.1])


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_region_matches_delaunay_away_from_the_boundary(seed: int) -> None:
    from scipy.spatial import Delaunay

    rng = np.random.default_rng(seed)
    Q = rng.normal(size=(12, 3))
    region = TaughtRegion(Q)
    tri = Delaunay(Q)
    pts = rng.normal(size=(30, 3)) * 1.5
    for p in pts:
        ref = tri.find_simplex(p) >= 0
        if ref == tri.find_simplex(p, tol=1e-4) >= 0:  # not within ~1e-4 of the boundary
            assert region.contains(p) == ref
