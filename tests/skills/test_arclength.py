from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from skills.arclength import (
    arc_derivatives,
    arc_length_from_trajectory,
    noise_level,
    smoothing_samples,
    speeds_and_arc_length,
)
from skills.errors import (
    NonFiniteError,
    ShapeError,
    SkillsError,
    TimeError,
)

SETTINGS = settings(max_examples=40, deadline=None)
RADIUS = 0.7
ARC = 2.5  # radians of the circle traversed


def minimum_jerk(u: np.ndarray) -> np.ndarray:
    return 10 * u**3 - 15 * u**4 + 6 * u**5


def circle(phi: np.ndarray) -> np.ndarray:
    return RADIUS * np.stack([np.cos(phi), np.sin(phi), 0.0 * phi], axis=1)


def warped_times(rng: np.random.Generator, n: int, duration: float) -> np.ndarray:
    """Sorted, strictly increasing, non-uniform time stamps from 0 to duration."""
    inner = np.sort(rng.uniform(0.0, duration, n - 2))
    t = np.concatenate([[0.0], inner, [duration]])
    return t[np.concatenate([[True], np.diff(t) > 1e-9])]


def test_length_of_circular_arc_with_min_jerk_timing() -> None:
    t = np.linspace(0.0, 2.0, 2001)
    y = circle(ARC * minimum_jerk(t / 2.0))
    s = arc_length_from_trajectory(t, y)
    assert s[0] == 0.0
    assert np.all(np.diff(s) >= 0.0)
    assert s[-1] == pytest.approx(RADIUS * ARC, rel=1e-5)


@SETTINGS
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(500, 3000))
def test_length_with_non_uniform_time_stamps(seed: int, n: int) -> None:
    rng = np.random.default_rng(seed)
    t = warped_times(rng, n, 1.5)
    y = circle(ARC * minimum_jerk(t / 1.5))
    s = arc_length_from_trajectory(t, y)
    # Textbook reference: the arc length of a circle is r * angle.
    ref = RADIUS * ARC * minimum_jerk(t / 1.5)
    assert np.max(np.abs(s - ref)) <= 2e-3 * RADIUS * ARC


def test_straight_line_at_constant_speed_is_exact() -> None:
    t = np.linspace(0.0, 1.0, 11)
    y = np.outer(t, [3.0, 4.0])
    s = arc_length_from_trajectory(t, y)
    np.testing.assert_allclose(s, 5.0 * t, atol=1e-12)


def test_one_dimensional_input_and_two_samples() -> None:
    s = arc_length_from_trajectory([0.0, 1.0], [1.0, -1.0])
    np.testing.assert_allclose(s, [0.0, 2.0])


def _reference_derivatives(s: np.ndarray, y: np.ndarray, delta: float
                           ) -> tuple[np.ndarray, np.ndarray]:
    """Loop implementation of the step rule with np.polyfit quadratics (independent code)."""
    n = s.size
    yp = np.empty_like(y)
    ypp = np.empty_like(y)
    for k in range(n):
        fwd = next((j for j in range(k + 1, n) if s[j] - s[k] >= delta), None)
        bwd = next((j for j in range(k - 1, -1, -1) if s[k] - s[j] >= delta), None)
        if fwd is not None and bwd is not None:
            idx = [bwd, k, fwd]
        elif fwd is not None:
            fwd2 = next(j for j in range(fwd + 1, n) if s[j] - s[fwd] >= delta)
            idx = [k, fwd, fwd2]
        else:
            assert bwd is not None
            bwd2 = next(j for j in range(bwd - 1, -1, -1) if s[bwd] - s[j] >= delta)
            idx = [bwd2, bwd, k]
        for j in range(y.shape[1]):
            c = np.polyfit(s[idx] - s[k], y[idx, j], 2)
            yp[k, j] = c[1]
            ypp[k, j] = 2 * c[0]
    return yp, ypp


def test_step_rule_matches_loop_reference() -> None:
    rng = np.random.default_rng(7)
    t = warped_times(rng, 300, 1.0)
    y = circle(ARC * minimum_jerk(t))
    _, s = speeds_and_arc_length(t, y)
    delta = 0.02 * s[-1]
    yp, ypp = arc_derivatives(s, y, delta)
    ref_p, ref_pp = _reference_derivatives(s, y, delta)
    np.testing.assert_allclose(yp, ref_p, atol=1e-8)
    np.testing.assert_allclose(ypp, ref_pp, atol=1e-6)


@SETTINGS
@given(seed=st.integers(0, 2**31 - 1), frac=st.floats(0.003, 0.03))
def test_unit_tangent_and_curvature_of_a_circle(seed: int, frac: float) -> None:
    rng = np.random.default_rng(seed)
    t = warped_times(rng, 1500, 1.0)
    phi = ARC * minimum_jerk(t)
    y = circle(phi)
    _, s = speeds_and_arc_length(t, y)
    yp, ypp = arc_derivatives(s, y, frac * s[-1])
    tangent = np.stack([-np.sin(phi), np.cos(phi), 0 * phi], axis=1)
    normal = -np.stack([np.cos(phi), np.sin(phi), 0 * phi], axis=1) / RADIUS
    assert np.max(np.abs(np.linalg.norm(yp, axis=1) - 1.0)) < 5e-3       # (3.29)
    assert np.max(np.linalg.norm(yp - tangent, axis=1)) < 1e-2
    # y'' = curvature * normal = -y / r^2; first order at uneven steps, so a looser bound.
    assert np.sqrt(np.mean(np.sum((ypp - normal) ** 2, axis=1))) < 0.05 / RADIUS


def test_ends_are_second_order_not_first_order() -> None:
    # The first-order quotient (3.41) has an O(delta |y''|) error in y' at the ends; the
    # one-sided quadratic does not (regression: keep the improvement).
    t = np.linspace(0.0, 1.0, 1001)
    phi = ARC * minimum_jerk(t)
    y = circle(phi)
    _, s = speeds_and_arc_length(t, y)
    delta = 0.01 * s[-1]
    yp, _ = arc_derivatives(s, y, delta)
    tangent0 = np.array([-np.sin(phi[0]), np.cos(phi[0]), 0.0])
    first_order = (y[np.searchsorted(s, delta)] - y[0]) / (s[np.searchsorted(s, delta)])
    assert np.linalg.norm(yp[0] - tangent0) < 0.1 * np.linalg.norm(first_order - tangent0)


def test_arc_derivative_errors() -> None:
    s = np.linspace(0.0, 1.0, 10)
    y = np.zeros((10, 2))
    with pytest.raises(ShapeError):
        arc_derivatives(s, y[:5], 0.1)
    with pytest.raises(TimeError):
        arc_derivatives(s[::-1], y, 0.1)
    with pytest.raises(TimeError):
        arc_derivatives(s, y, 0.0)
    with pytest.raises(SkillsError):
        arc_derivatives(s, y, 2.0)
    with pytest.raises(NonFiniteError):
        arc_derivatives(np.where(s > 0.5, np.nan, s), y, 0.1)


# -- measurement noise ------------------------------------------------------------------------
def test_savitzky_golay_filter_keeps_noisy_arc_length_within_a_tenth_of_a_percent() -> None:
    """Regression (issue 14): 0.1 mm of white noise at 1 kHz inflated L by 4 % (unfiltered)."""
    rng = np.random.default_rng(7)
    t = np.linspace(0.0, 2.0, 2001)
    clean = circle(ARC * minimum_jerk(t / 2.0))
    noisy = clean + rng.normal(0.0, 1e-4, clean.shape)
    true = RADIUS * ARC
    raw = arc_length_from_trajectory(t, noisy, smoothing=None)[-1]
    filtered = arc_length_from_trajectory(t, noisy)[-1]
    assert raw / true - 1.0 > 0.02                      # the problem
    assert abs(filtered / true - 1.0) < 1e-3            # the fix
    assert smoothing_samples(t, noisy, 0.1) == 101
    assert noise_level(noisy) == pytest.approx(1e-4, rel=0.15)
    # no noise: no filter, the estimate is exactly the unfiltered one
    assert smoothing_samples(t, clean, 0.1) == 0
    np.testing.assert_array_equal(arc_length_from_trajectory(t, clean),
                                  arc_length_from_trajectory(t, clean, smoothing=None))


def test_filter_needs_uniform_dense_samples() -> None:
    rng = np.random.default_rng(3)
    t = np.linspace(0.0, 1.0, 1001)
    y = circle(ARC * minimum_jerk(t)) + rng.normal(0.0, 1e-4, (1001, 3))
    assert smoothing_samples(t, y, 0.1) == 101
    assert smoothing_samples(t, y, None) == 0
    assert smoothing_samples(t[::50], y[::50], 0.1) == 0         # 3 samples a window
    tj = t + np.r_[0.0, rng.uniform(-2e-4, 2e-4, 999), 0.0]      # 20 % jitter
    assert smoothing_samples(tj, y, 0.1) == 0
    sdot, _ = speeds_and_arc_length(tj, y)
    np.testing.assert_array_equal(sdot, speeds_and_arc_length(tj, y, None)[0])
    with pytest.raises(SkillsError):
        arc_length_from_trajectory(t, y, smoothing=-1.0)
