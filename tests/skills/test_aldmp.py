from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from scipy.spatial import cKDTree

from skills import speed_profile
from skills.aldmp import ALDMP
from skills.basis import RBFBasis
from skills.dmp import DMP
from skills.errors import (
    NonFiniteError,
    ShapeError,
    SkillsError,
    TimeError,
    TooFewSamplesError,
    UnknownOptionError,
    ZeroLengthError,
)

SETTINGS = settings(max_examples=30, deadline=None)
T_FAST = 0.5345   # duration of the faster movement of Fig. 3.6


def minimum_jerk(u: np.ndarray) -> np.ndarray:
    return 10 * u**3 - 15 * u**4 + 6 * u**5


def curve(p: np.ndarray) -> np.ndarray:
    """A 3-D test path, parameter p in [0, 1] (not arc length)."""
    return np.stack([p, 0.3 * np.sin(np.pi * p), 0.1 * p**2], axis=1)


def thesis_warp(u: np.ndarray) -> np.ndarray:
    """Normalised time warp whose speed factor is 2(t+1)e^((t+1)^2-2) (Fig. 3.6)."""
    t = u * T_FAST
    g = np.exp((t + 1) ** 2 - 2) - np.exp(-1.0)
    return g / (np.exp((T_FAST + 1) ** 2 - 2) - np.exp(-1.0))


def demo(timing: str = "mj", duration: float = 1.0, n: int = 1001
         ) -> tuple[np.ndarray, np.ndarray]:
    u = np.linspace(0.0, 1.0, n)
    t = u * duration
    p = minimum_jerk(thesis_warp(u)) if timing == "thesis" else minimum_jerk(u)
    return t, curve(p)


def reference_path(n: int) -> tuple[np.ndarray, float]:
    """The test path at n points uniform in arc length, by brute-force quadrature."""
    p = np.linspace(0.0, 1.0, 200001)
    y = curve(p)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(y, axis=0), axis=1))])
    sq = np.linspace(0.0, s[-1], n)
    return curve(np.interp(sq, s, p)), float(s[-1])


def rms(a: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(a**2, axis=1))))


@pytest.fixture(scope="module")
def fitted() -> ALDMP:
    return ALDMP.fit(*demo("mj"))


# --- the key property (Fig. 3.6) -------------------------------------------------------------

def test_weights_and_path_unchanged_by_nonlinear_retiming() -> None:
    # Measured: weights differ by 3e-5 (relative), paths by 2e-6 L.
    slow = ALDMP.fit(*demo("mj", duration=1.0))
    fast = ALDMP.fit(*demo("thesis", duration=T_FAST))
    rel = np.linalg.norm(slow.weights_ - fast.weights_) / np.linalg.norm(slow.weights_)
    assert rel < 1e-4
    _, p_slow = slow.path(200)
    _, p_fast = fast.path(200)
    assert rms(p_slow - p_fast) < 1e-5 * slow.length_
    assert fast.length_ == pytest.approx(slow.length_, rel=1e-5)
    # ... while the speed profiles differ (the retiming is not a linear scaling of tau).
    x = np.exp(-2.0 * np.linspace(0.0, 1.0, 50))
    assert np.max(np.abs(fast.speed(x) - slow.speed(x))) > 0.5


@st.composite
def monotone_warps(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray]:
    """Random monotone time warp w(u) = u + sum a_j sin(j pi u)/(j pi), sum |a_j| < 1, on
    uniform or jittered time stamps of random count and duration."""
    a = np.array(draw(st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4)))
    a = a / (np.sum(np.abs(a)) + 1e-9) * draw(st.floats(0.0, 0.9))
    n = draw(st.integers(500, 2000))
    duration = draw(st.floats(0.3, 5.0))
    if draw(st.booleans()):
        rng = np.random.default_rng(draw(st.integers(0, 2**31 - 1)))
        u = np.concatenate([[0.0], np.sort(rng.uniform(0, 1, n - 2)), [1.0]])
        u = u[np.concatenate([[True], np.diff(u) > 1e-9])]
    else:
        u = np.linspace(0.0, 1.0, n)
    j = np.arange(1, 5)
    w = u + np.sum(a * np.sin(j * np.pi * u[:, None]) / (j * np.pi), axis=1)
    return u * duration, curve(minimum_jerk(w))


@SETTINGS
@given(warp=monotone_warps())
def test_weights_and_path_invariant_to_random_monotone_warps(
        warp: tuple[np.ndarray, np.ndarray], fitted: ALDMP) -> None:
    # Measured over 30 seeded warps: weights <= 8.5e-4 relative, path <= 5.2e-5 L.
    model = ALDMP.fit(*warp)
    rel = np.linalg.norm(model.weights_ - fitted.weights_) / np.linalg.norm(fitted.weights_)
    assert rel < 3e-3
    _, p = model.path(200)
    _, p_ref = fitted.path(200)
    assert rms(p - p_ref) < 2e-4 * fitted.length_
    assert model.reproduction_duration() == pytest.approx(warp[0][-1], rel=0.03)


# --- path ------------------------------------------------------------------------------------

def test_path_matches_the_demonstrated_curve(fitted: ALDMP) -> None:
    ref, length = reference_path(200)
    s, p = fitted.path(200)
    assert fitted.length_ == pytest.approx(length, rel=1e-5)
    np.testing.assert_allclose(s, np.linspace(0.0, length, 200), rtol=2e-5)
    assert rms(p - ref) < 1e-4 * length       # measured 4.6e-5 L with 20 kernels
    np.testing.assert_array_equal(p[0], curve(np.zeros(1))[0])
    assert np.linalg.norm(p[-1] - ref[-1]) < 2e-4 * length   # reaches the goal


@pytest.mark.parametrize(("n_weights", "tol"), [(20, 2e-2), (50, 3e-3)])
def test_path_has_unit_speed_and_length_l(n_weights: int, tol: float) -> None:
    # |y'| = 1 (3.29) holds up to the forcing-term fit: measured max |1 - |y'|| = 1.1e-2
    # with 20 kernels (rms 3.4e-3), 1.4e-3 with 50.
    model = ALDMP.fit(*demo("mj"), n_weights=n_weights)
    s, p = model.path(4001)
    speed = np.linalg.norm(np.diff(p, axis=0), axis=1) / np.diff(s)
    assert np.max(np.abs(speed - 1.0)) < tol
    assert np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)) == pytest.approx(
        model.length_, rel=tol / 4)


def test_path_against_independent_ode_solution(fitted: ALDMP) -> None:
    # (3.30)-(3.32) integrated in s by a general-purpose adaptive solver.
    m = fitted
    basis = RBFBasis(m.n_weights, m.alpha_x)

    def rhs(s: float, state: np.ndarray) -> np.ndarray:
        y, z = state[:3], state[3:]
        x = np.exp(-m.alpha_x * s / m.length_)
        f = basis.row(x) @ m.weights_
        return np.concatenate([z, m.alpha_z * (m.beta_z * (m.goal_ - y) - z) + f]) / m.length_

    s, p = m.path(101)
    sol = solve_ivp(rhs, (0.0, m.length_), np.concatenate([m.start_, m.length_ *
                                                           m.start_tangent_]),
                    t_eval=s, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(p, sol.y[:3].T, atol=1e-6 * m.length_)


# --- reproduction in time --------------------------------------------------------------------

@pytest.mark.parametrize("timing", ["mj", "thesis"])
def test_rollout_reproduces_demonstration_and_duration(timing: str) -> None:
    # Measured: duration within 0.2 %, RMSE 3.1e-3 (mj) and 2.7e-3 (thesis) of the range.
    t, y = demo(timing)
    model = ALDMP.fit(t, y)
    tr, yr = model.rollout(0.001)
    assert tr[0] == 0.0
    np.testing.assert_allclose(np.diff(tr), 0.001, rtol=1e-9)
    assert tr[-1] == pytest.approx(t[-1], rel=0.01)
    assert model.reproduction_duration() == pytest.approx(1.0, rel=0.005)
    y_at = np.stack([np.interp(tr, t, y[:, j]) for j in range(3)], axis=1)
    assert rms(yr - y_at) < 6e-3 * np.ptp(y, axis=0).max()
    _, p = model.path(2)
    np.testing.assert_allclose(yr[-1], p[-1], atol=1e-12)   # ends exactly at the path end
    assert np.linalg.norm(yr[-1] - y[-1]) < 2e-4 * model.length_


def test_thesis_speed_fit_is_available_but_ends_early() -> None:
    # The linear fit (3.49)-(3.51) overestimates the speed near the ends (measured -3.6 %).
    model = ALDMP.fit(*demo("mj"), speed_fit="thesis")
    assert 0.9 < model.reproduction_duration() < 0.99


def test_rollout_against_time_domain_ode(fitted: ALDMP) -> None:
    # Independent check of the exact roll-out: (3.60)-(3.62) in time by an adaptive solver,
    # with the same speed floor, stopped when s reaches L.
    m = fitted
    basis = RBFBasis(m.n_weights, m.alpha_x)
    grid = np.exp(-m.alpha_x * np.linspace(0.0, 1.0, 4001))
    floor = speed_profile.SPEED_FLOOR_FRACTION * m.speed(grid).max()

    def rhs(_t: float, state: np.ndarray) -> np.ndarray:
        y, z, x = state[:3], state[3:6], state[6]
        sdot = max(m.speed(np.array([x]))[0], floor)
        f = basis.row(x) @ m.weights_
        dz = m.alpha_z * (m.beta_z * (m.goal_ - y) - z) + f
        return np.concatenate([z, dz, [-m.alpha_x * x]]) * sdot / m.length_

    tr, yr = m.rollout(0.002)
    inside = tr < m.reproduction_duration()
    sol = solve_ivp(rhs, (0.0, tr[inside][-1]), np.concatenate(
        [m.start_, m.length_ * m.start_tangent_, [1.0]]), t_eval=tr[inside], rtol=1e-9,
        atol=1e-11, max_step=0.002)
    assert np.max(np.abs(sol.y[:3].T - yr[inside])) < 1e-6 * m.length_   # measured 4e-8 L


def test_stepper_is_euler_and_agrees_with_rollout_to_order_dt(fitted: ALDMP) -> None:
    errors = []
    for dt in (0.002, 0.001):
        tr, yr = fitted.rollout(dt)
        stepper = fitted.stepper(dt)
        ys = [stepper.y]
        while not stepper.done:
            y, yd = stepper.step()
            ys.append(y)
        assert np.all(yd == 0.0)
        assert stepper.x == pytest.approx(np.exp(-fitted.alpha_x))
        assert stepper.s == pytest.approx(fitted.length_)
        ys_arr = np.array(ys)
        assert abs(len(ys_arr) - len(yr)) <= 2
        n = min(len(ys_arr), len(yr))
        errors.append(np.max(np.abs(ys_arr[:n] - yr[:n])))
        assert stepper.t == pytest.approx(fitted.reproduction_duration(), abs=dt)
        # After the end: hold the position, zero velocity.
        y_end, yd_end = stepper.step()
        np.testing.assert_array_equal(y_end, ys_arr[-1])
        assert not np.any(yd_end)
    assert errors[1] < 3e-3 * fitted.length_
    assert 1.6 < errors[0] / errors[1] < 2.4                    # first order in dt


def test_stepper_reset_and_measured_position(fitted: ALDMP) -> None:
    stepper = fitted.stepper(0.001)
    first = [stepper.step()[0] for _ in range(5)]
    stepper.reset()
    assert stepper.k == 0 and stepper.t == 0.0 and stepper.x == 1.0
    again = [stepper.step()[0] for _ in range(5)]
    np.testing.assert_array_equal(first, again)
    y, _ = stepper.step(y_measured=again[-1] + 0.01)
    assert np.linalg.norm(y - again[-1]) > 0.005
    with pytest.raises(ShapeError):
        stepper.step(y_measured=np.zeros(2))


# --- speed profile ---------------------------------------------------------------------------

def test_speed_replacement_leaves_path_unchanged(fitted: ALDMP) -> None:
    # sdot = 1 (v = 0): time equals arc length, so sample k lies at s = k dt on the path.
    unit = fitted.retarget(speed_weights=np.zeros(fitted.n_speed_weights))
    assert unit.reproduction_duration() == pytest.approx(fitted.length_, rel=1e-12)
    tr, yr = unit.rollout(0.01)
    s_path, p = unit.path(len(tr))
    inside = tr <= fitted.length_
    n = int(np.sum(inside))
    _, dense = fitted.path(20001)
    s_dense = np.linspace(0.0, fitted.length_, 20001)
    at = np.stack([np.interp(tr[:n], s_dense, dense[:, j]) for j in range(3)], axis=1)
    assert np.max(np.abs(yr[:n] - at)) < 1e-6 * fitted.length_
    # Any other positive profile: every sample lies on the same path.
    rng = np.random.default_rng(5)
    other = fitted.retarget(speed_weights=rng.uniform(0.0, 3.0, 7))
    _, yo = other.rollout(0.001)
    _, finer = fitted.path(400001)
    dist, _ = cKDTree(finer).query(yo)
    assert np.max(dist) < 1e-5 * fitted.length_
    _, p_other = other.path(200)
    np.testing.assert_array_equal(p_other, fitted.path(200)[1])


def test_speed_tends_to_one_beyond_the_demonstration(fitted: ALDMP) -> None:
    assert fitted.speed(np.array([1e-9]))[0] == pytest.approx(1.0, abs=1e-6)   # (3.48)
    with pytest.raises(SkillsError, match="positive somewhere"):
        fitted.retarget(speed_weights=-10.0 * np.ones(5))


# --- conversion, retargeting, serialisation ----------------------------------------------

def test_to_dmp_reproduces_the_aldmp_trajectory(fitted: ALDMP) -> None:
    # The AL-DMP reproduction starts at the floored speed of its fitted profile (~2.5 % of the
    # peak); the DMP starts with that velocity (3.3.4, issue 14): measured 9.3e-5 relative
    # RMSE (6.5e-4 from rest).
    tr, yr = fitted.rollout(0.001)
    dmp = fitted.to_dmp(0.001)
    assert isinstance(dmp, DMP)
    td, yd = dmp.rollout(0.001)
    n = min(len(td), len(tr))
    assert abs(len(td) - len(tr)) <= 1
    rel = rms(yd[:n] - yr[:n]) / rms(yr - yr.mean(axis=0))
    assert rel < 1e-4
    np.testing.assert_allclose(dmp.goal_, yr[-1])
    v0 = (yr[1] - yr[0]) / 0.001
    np.testing.assert_allclose(dmp.start_velocity_, v0, atol=0.02 * np.abs(v0).max())
    assert DMP.from_dict(dmp.to_dict()).start_velocity_.tolist() == dmp.start_velocity_.tolist()
    from_rest = DMP(dmp.weights_, dmp.start_, dmp.goal_, dmp.duration_)
    _, y0 = from_rest.rollout(0.001)
    assert rms(y0[:n] - yr[:n]) / rms(yr - yr.mean(axis=0)) > 5 * rel


def test_retarget(fitted: ALDMP) -> None:
    new = fitted.retarget(start=fitted.start_ + 0.1, goal=fitted.goal_ + [0.2, -0.1, 0.0])
    _, p = new.path(200)
    np.testing.assert_array_equal(p[0], fitted.start_ + 0.1)
    assert np.linalg.norm(p[-1] - new.goal_) < 2e-4 * fitted.length_
    np.testing.assert_array_equal(new.weights_, fitted.weights_)
    longer = fitted.retarget(length=2 * fitted.length_)
    assert longer.length_ == 2 * fitted.length_
    assert longer.reproduction_duration() > fitted.reproduction_duration()


def test_amplitude_scaling() -> None:
    t = np.linspace(0.0, 1.0, 1001)
    p = minimum_jerk(t)
    y = curve(p) + np.outer(p, [0.0, 0.2, 0.0])     # goal != start in every dimension
    model = ALDMP.fit(t, y, scaling="amplitude")
    plain = ALDMP.fit(t, y)
    assert rms(model.path(200)[1] - plain.path(200)[1]) < 1e-4 * model.length_
    bigger = model.retarget(goal=model.start_ + 2 * (model.goal_ - model.start_))
    _, p_big = bigger.path(200)
    assert np.linalg.norm(p_big[-1] - bigger.goal_) < 2e-3 * model.length_
    assert np.linalg.norm(bigger.start_tangent_) == pytest.approx(1.0)
    y_closed = y.copy()
    y_closed[:, 2] = 0.05 * np.sin(np.pi * t)   # returns to its start in dimension 2
    with pytest.raises(SkillsError, match="scaling='none'"):
        ALDMP.fit(t, y_closed, scaling="amplitude")


def test_dict_round_trip_is_exact(fitted: ALDMP) -> None:
    d = json.loads(json.dumps(fitted.to_dict()))
    assert d["kind"] == "aldmp"
    back = ALDMP.from_dict(d)
    for name in ("weights_", "speed_weights_", "start_", "goal_", "start_tangent_"):
        np.testing.assert_array_equal(getattr(back, name), getattr(fitted, name))
    assert back.length_ == fitted.length_ and back.duration_ == fitted.duration_
    assert (back.alpha_z, back.beta_z, back.alpha_x, back.scaling) == (
        fitted.alpha_z, fitted.beta_z, fitted.alpha_x, fitted.scaling)
    np.testing.assert_array_equal(back.rollout(0.01)[1], fitted.rollout(0.01)[1])
    assert back.to_dict() == d
    with pytest.raises(SkillsError, match="kind 'aldmp'"):
        ALDMP.from_dict({**d, "kind": "dmp"})
    with pytest.raises(SkillsError, match="missing"):
        ALDMP.from_dict({"kind": "aldmp"})


def test_attributes(fitted: ALDMP) -> None:
    assert (fitted.n_weights, fitted.n_speed_weights, fitted.n_dims) == (20, 20, 3)
    assert fitted.duration_ == 1.0
    assert np.linalg.norm(fitted.start_tangent_) == pytest.approx(1.0)
    assert "ALDMP(" in repr(fitted)
    with pytest.raises(ValueError):
        fitted.weights_[0, 0] = 1.0


# --- errors ----------------------------------------------------------------------------------

def test_zero_length_path() -> None:
    t = np.linspace(0.0, 1.0, 100)
    with pytest.raises(ZeroLengthError):
        ALDMP.fit(t, np.ones((100, 3)))
    with pytest.raises(ZeroLengthError):
        ALDMP.fit(t, np.ones((100, 3)) + 1e-14 * np.sin(t)[:, None])
    with pytest.raises(ZeroLengthError):
        ALDMP(np.zeros((5, 2)), np.zeros(5), 0.0, [0, 0], [1, 1])


def test_input_errors() -> None:
    t, y = demo("mj", n=101)
    with pytest.raises(TooFewSamplesError):
        ALDMP.fit(t[:15], y[:15], n_weights=20)
    with pytest.raises(TooFewSamplesError):
        ALDMP.fit(t[:25], y[:25], n_weights=20, n_speed_weights=30)
    with pytest.raises(ShapeError):
        ALDMP.fit(t, y[:-1])
    with pytest.raises(ShapeError):
        ALDMP.fit(t, y[:, :, None])
    bad = y.copy()
    bad[3, 1] = np.nan
    with pytest.raises(NonFiniteError):
        ALDMP.fit(t, bad)
    with pytest.raises(TimeError):
        ALDMP.fit(t[::-1], y)
    with pytest.raises(UnknownOptionError):
        ALDMP.fit(t, y, scaling="goal")          # type: ignore[arg-type]
    with pytest.raises(UnknownOptionError):
        ALDMP.fit(t, y, speed_fit="fast")        # type: ignore[arg-type]
    with pytest.raises(SkillsError, match="L / 4"):
        ALDMP.fit(t, y, arc_step=10.0)
    with pytest.raises(TimeError):
        ALDMP.fit(t, y, arc_step=-1.0)
    model = ALDMP.fit(t, y)
    with pytest.raises(TimeError):
        model.rollout(0.0)
    with pytest.raises(ShapeError):
        model.path(1)
    with pytest.raises(ShapeError):
        ALDMP(np.zeros((5, 2)), np.zeros(5), 1.0, [0, 0, 0], [1, 1])


def test_one_dimensional_demo_and_offset_time() -> None:
    t = np.linspace(2.0, 3.0, 501)
    y = minimum_jerk(t - 2.0)
    model = ALDMP.fit(t, y, n_speed_weights=5)
    assert model.n_dims == 1 and model.duration_ == pytest.approx(1.0)
    assert model.length_ == pytest.approx(1.0, rel=1e-5)
    _, p = model.path(11)
    np.testing.assert_allclose(p[:, 0], np.linspace(0.0, 1.0, 11), atol=5e-4)
