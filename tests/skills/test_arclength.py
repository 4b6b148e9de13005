from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from skills.aldmp import ALDMP
from skills.arclength import (
    PAUSE_SPEED_FRACTION,
    arc_derivatives,
    arc_length_from_trajectory,
    find_pauses,
    remove_standstills,
    speeds_and_arc_length,
    split_at_pauses,
)
from skills.errors import (
    NonFiniteError,
    PauseError,
    ShapeError,
    SkillsError,
    TimeError,
    TooFewSamplesError,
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


def paused_demo(pause_start: float = 0.8, pause_len: float = 0.4, dt: float = 0.002
                ) -> tuple[np.ndarray, np.ndarray]:
    """Reach to a via point, hold still, then reach to the goal (all minimum jerk)."""
    t = np.arange(0.0, 2 * pause_start + pause_len + dt / 2, dt)
    a = np.array([0.0, 0.0])
    b = np.array([0.3, 0.2])
    c = np.array([0.5, -0.1])
    u1 = np.clip(t / pause_start, 0, 1)
    u2 = np.clip((t - pause_start - pause_len) / pause_start, 0, 1)
    y = a + np.outer(minimum_jerk(u1), b - a) + np.outer(minimum_jerk(u2), c - b)
    return t, y


def test_find_pauses_reports_interior_stop_only() -> None:
    t, y = paused_demo()
    pauses = find_pauses(t, y)
    assert len(pauses) == 1
    begin, end = pauses[0]
    # Speed < 2 % of peak from a little before 0.8 s to a little after 1.2 s.
    assert 0.7 < begin <= 0.8 and 1.2 <= end < 1.3
    # The rests at both ends of a point-to-point movement are not pauses.
    tt = np.linspace(0.0, 1.0, 501)
    assert find_pauses(tt, np.outer(minimum_jerk(tt), [1.0, 2.0])) == []


def test_cusp_is_a_pause() -> None:
    t = np.linspace(0.0, 1.0, 1001)
    y = np.outer(np.sin(np.pi * t), [1.0, 0.5])   # out and back: speed 0 at t = 0.5
    pauses = find_pauses(t, y)
    assert len(pauses) == 1
    assert pauses[0][0] == pytest.approx(0.5, abs=0.02)


def test_min_duration_filters_short_slow_downs() -> None:
    t = np.linspace(0.0, 1.0, 1001)
    y = np.outer(np.sin(np.pi * t), [1.0, 0.5])
    assert find_pauses(t, y, min_duration=0.05) == []


def test_split_at_pauses_gives_fittable_segments() -> None:
    t, y = paused_demo()
    segments = split_at_pauses(t, y)
    assert len(segments) == 2
    (t1, y1), (t2, y2) = segments
    assert t1[0] == 0.0 and t2[-1] == t[-1]
    assert t1[-1] < 0.81 and t2[0] > 1.19
    for ts, ys in segments:
        assert find_pauses(ts, ys) == []
        model = ALDMP.fit(ts, ys)
        _, path = model.path(50)
        np.testing.assert_allclose(path[0], ys[0], atol=1e-12)
        assert np.linalg.norm(path[-1] - ys[-1]) < 1e-3 * model.length_


def test_split_without_pause_returns_whole() -> None:
    t = np.linspace(0.0, 1.0, 201)
    y = np.outer(minimum_jerk(t), [1.0, -1.0])
    (ts, ys), = split_at_pauses(t, y)
    np.testing.assert_array_equal(ts, t)
    np.testing.assert_array_equal(ys, y)


def test_fit_refuses_a_pause_and_names_its_time() -> None:
    t, y = paused_demo()
    with pytest.raises(PauseError, match=r"t = 0\.7\d* s to 1\.2\d* s.*split_at_pauses"):
        ALDMP.fit(t, y)


def test_pause_option_and_input_errors() -> None:
    t, y = paused_demo()
    with pytest.raises(SkillsError):
        find_pauses(t, y, speed_fraction=1.5)
    with pytest.raises(SkillsError):
        split_at_pauses(t, y, min_duration=-1.0)
    with pytest.raises(TimeError):
        find_pauses(t[::-1], y)
    with pytest.raises(ShapeError):
        find_pauses(t, y[:-1])
    with pytest.raises(TooFewSamplesError):
        find_pauses(t[:1], y[:1])


# -- standstills ----------------------------------------------------------------------------
def guided_in_presses(seed: int, n_segments: int, n_dims: int
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A demonstration guided in presses: constant-velocity moves between holds (the arm at
    rest, the same position repeated), sampled at jittered steps. Also returns which samples
    end a move."""
    rng = np.random.default_rng(seed)
    y = [rng.normal(size=n_dims)]
    dt = [0.0]
    moves = [False]
    for k in range(n_segments):
        n = int(rng.integers(2, 30))
        step = 0.01 * rng.uniform(1.0, 3.0)
        if k % 2 == 0 or rng.uniform() < 0.3:            # a move
            v = rng.normal(size=n_dims)
            v *= rng.uniform(0.2, 1.0) / np.linalg.norm(v)
            for _ in range(n):
                h = step * rng.uniform(0.5, 1.5)
                y.append(y[-1] + v * h)
                dt.append(h)
                moves.append(True)
        else:                                             # a hold
            for _ in range(n):
                y.append(y[-1].copy())
                dt.append(step * rng.uniform(0.5, 1.5))
                moves.append(False)
    return np.cumsum(dt), np.array(y), np.array(moves)


@SETTINGS
@given(seed=st.integers(0, 2**31 - 1), n_segments=st.integers(1, 12),
       n_dims=st.integers(1, 7))
def test_standstills_removed_keep_every_move_and_its_speed(seed: int, n_segments: int,
                                                           n_dims: int) -> None:
    t, y, moves = guided_in_presses(seed, n_segments, n_dims)
    t2, y2, removed = remove_standstills(t, y)
    assert t2[0] == 0.0 and np.all(np.diff(t2) > 0.0)
    assert removed == pytest.approx(t[-1] - t[0] - t2[-1], abs=1e-12)
    assert removed == pytest.approx(float(np.sum(np.diff(t)[~moves[1:]])), abs=1e-9)
    # every moving sample is kept, in order, and keeps the duration of its own step
    np.testing.assert_array_equal(y2, np.vstack([y[:1], y[moves]]))
    np.testing.assert_allclose(np.diff(t2), np.diff(t)[moves[1:]], rtol=0, atol=1e-12)
    # the course is unchanged: the same polyline length
    assert np.sum(np.linalg.norm(np.diff(y2, axis=0), axis=1)) == pytest.approx(
        np.sum(np.linalg.norm(np.diff(y, axis=0), axis=1)), rel=1e-12)


@SETTINGS
@given(seed=st.integers(0, 2**31 - 1), n_segments=st.integers(1, 12),
       n_dims=st.integers(1, 7))
def test_removing_standstills_is_idempotent(seed: int, n_segments: int, n_dims: int) -> None:
    t, y, _ = guided_in_presses(seed, n_segments, n_dims)
    t2, y2, _ = remove_standstills(t, y)
    t3, y3, removed = remove_standstills(t2, y2)
    assert removed == 0.0
    np.testing.assert_array_equal(t3, t2)
    np.testing.assert_array_equal(y3, y2)


@SETTINGS
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(2, 400), frac=st.floats(0.001, 0.5))
def test_no_fast_sample_is_ever_dropped(seed: int, n: int, frac: float) -> None:
    """On any input (noise, creeping, reversals): a sample is dropped only when the step into
    it is at most ``frac`` of the peak step speed (an independent loop)."""
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.001, 0.05, n))
    y = np.cumsum(rng.normal(size=(n, 2)) * rng.choice([0.0, 1e-4, 1.0], size=(n, 1)), axis=0)
    t2, y2, _ = remove_standstills(t, y, speed_fraction=frac)
    speeds = [float(np.linalg.norm(y[k] - y[k - 1]) / (t[k] - t[k - 1])) for k in range(1, n)]
    peak = max(speeds)
    kept = [0] + [k for k in range(1, n) if speeds[k - 1] > frac * peak]
    if peak == 0.0:
        kept = list(range(n))
    elif kept[-1] != n - 1 and np.any(y[-1] != y[kept[-1]]):
        kept.append(n - 1)                              # the goal after a final creep
    np.testing.assert_array_equal(y2, y[kept])
    np.testing.assert_array_equal(y2[[0, -1]], y[[0, -1]])
    assert t2[0] == 0.0 and np.all(np.diff(t2) > 0.0)


def test_keyboard_presses_become_a_regular_curve_for_the_aldmp() -> None:
    """Regression (the TUI fitted keyboard-guided recordings only after cutting the waits):
    three minimum-jerk presses with rests between them."""
    t = np.arange(0.0, 3.0, 0.01)
    s = np.zeros_like(t)
    for start in (0.2, 1.2, 2.2):                      # each press moves 0.2 in 0.5 s
        u = np.clip((t - start) / 0.5, 0.0, 1.0)
        s += 0.2 * minimum_jerk(u)
    y = np.stack([s, 0.5 * s, np.sin(s)], axis=1)
    assert find_pauses(t, y)
    with pytest.raises(PauseError):
        ALDMP.fit(t, y)
    t2, y2, removed = remove_standstills(t, y)
    assert not find_pauses(t2, y2)
    assert 1.5 < removed < 1.8             # 1.5 s at rest and the slowest ends of each press
    np.testing.assert_array_equal(y2[[0, -1]], y[[0, -1]])    # start and goal exact
    model = ALDMP.fit(t2, y2)
    _, path = model.path(50)
    assert np.linalg.norm(path[-1] - y[-1]) < 1e-3


def test_standstill_edge_cases_and_errors() -> None:
    t = np.linspace(0.0, 1.0, 11)
    still = np.ones((11, 2))
    t2, y2, removed = remove_standstills(t, still)      # nothing moves: nothing to cut
    np.testing.assert_array_equal(t2, t)
    assert removed == 0.0 and y2.shape == (11, 2)
    t2, y1, _ = remove_standstills(t, np.r_[np.zeros(5), np.linspace(0, 1, 6)])
    assert y1.ndim == 1 and y1.size == t2.size == 6     # 1-D in, 1-D out
    assert PAUSE_SPEED_FRACTION == 0.02
    with pytest.raises(SkillsError):
        remove_standstills(t, still, speed_fraction=1.0)
    with pytest.raises(TimeError):
        remove_standstills(t[::-1], still)
    with pytest.raises(ShapeError):
        remove_standstills(t, still[:-1])
