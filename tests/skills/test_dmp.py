from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from skills.basis import basis_centres, basis_widths
from skills.dmp import DMP, DMPStepper
from skills.errors import (
    NonFiniteError,
    ShapeError,
    SkillsError,
    TimeError,
    TooFewSamplesError,
    UnknownOptionError,
)
from skills.trajectory import Trajectory

SETTINGS = settings(max_examples=50, deadline=None)


def minimum_jerk(t: np.ndarray, start: np.ndarray, goal: np.ndarray, tau: float) -> np.ndarray:
    s = (t / tau)[:, None]
    return start + (goal - start) * (10 * s**3 - 15 * s**4 + 6 * s**5)


def demo(n_dims: int = 3, tau: float = 1.0, dt: float = 0.001, seed: int = 0
         ) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    t = np.arange(round(tau / dt) + 1) * dt
    return t, minimum_jerk(t, rng.normal(size=n_dims), rng.normal(size=n_dims), tau)


def rmse_relative(y: np.ndarray, ref: np.ndarray) -> float:
    return float(np.max(np.sqrt(np.mean((y - ref) ** 2, axis=0)) / np.ptp(ref, axis=0)))


def random_dmp(rng: np.random.Generator, n_dims: int = 3, n_weights: int = 10,
               tau: float = 1.0, scaling: str = "none") -> DMP:
    return DMP(200.0 * rng.normal(size=(n_weights, n_dims)), rng.normal(size=n_dims),
               rng.normal(size=n_dims), tau, scaling=scaling)  # type: ignore[arg-type]


# --- reproduction -------------------------------------------------------------------------

@pytest.mark.parametrize(("n_weights", "bound"), [(20, 1e-4), (40, 1e-5), (50, 1e-5)])
def test_reproduces_minimum_jerk_at_its_own_step(n_weights: int, bound: float) -> None:
    t, y = demo(n_dims=7)
    dmp = DMP.fit(t, y, n_weights)
    t_out, y_out = dmp.rollout(0.001)
    np.testing.assert_allclose(t_out, t, atol=1e-12)
    assert rmse_relative(y_out, y) <= bound


@pytest.mark.parametrize("scaling", ["none", "amplitude"])
def test_fit_accepts_one_dimensional_y(scaling: str) -> None:
    t, y = demo(n_dims=1)
    dmp = DMP.fit(t, y[:, 0], 30, scaling=scaling)  # type: ignore[arg-type]
    assert dmp.n_dims == 1 and dmp.n_weights == 30
    assert rmse_relative(dmp.rollout(0.001)[1], y) <= 2e-5


def test_fit_on_shifted_time_axis_is_the_same() -> None:
    t, y = demo()
    a = DMP.fit(t, y)
    b = DMP.fit(t + 12.5, y)
    np.testing.assert_allclose(b.weights_, a.weights_, rtol=1e-6, atol=1e-6)
    assert b.duration_ == pytest.approx(1.0)


def test_non_uniform_sampling_fit() -> None:
    rng = np.random.default_rng(3)
    t = np.sort(np.concatenate([[0.0, 1.0], rng.uniform(0.0, 1.0, 700)]))
    start, goal = np.array([0.2, -1.0]), np.array([1.0, 0.5])
    dmp = DMP.fit(t, minimum_jerk(t, start, goal, 1.0), 30)
    t_out, y_out = dmp.rollout(0.001)
    truth = minimum_jerk(t_out, start, goal, 1.0)
    assert rmse_relative(y_out, truth) <= 1e-4
    assert np.max(np.abs(y_out - truth) / np.ptp(truth, axis=0)) <= 5e-4


# --- integration against an independent reference -----------------------------------------

def reference_solution(dmp: DMP, t: np.ndarray) -> np.ndarray:
    """(A.38)-(A.41) integrated by an adaptive high-order solver, kernels written out."""
    c = basis_centres(dmp.n_weights, dmp.alpha_x)
    h = basis_widths(c)
    s = dmp.goal_ - dmp.start_ if dmp.scaling == "amplitude" else np.ones(dmp.n_dims)
    az, bz, tau, d = dmp.alpha_z, dmp.beta_z, dmp.duration_, dmp.n_dims

    def rhs(_: float, state: np.ndarray) -> np.ndarray:
        y, z, x = state[:d], state[d:2 * d], state[-1]
        psi = np.exp(-h * (x - c) ** 2)
        f = s * (psi @ dmp.weights_) / psi.sum() * x
        return np.concatenate([z / tau, (az * (bz * (dmp.goal_ - y) - z) + f) / tau,
                               [-dmp.alpha_x * x / tau]])

    x0 = np.concatenate([dmp.start_, np.zeros(d), [1.0]])
    sol = solve_ivp(rhs, (0.0, t[-1]), x0, t_eval=t, method="DOP853", rtol=1e-12, atol=1e-12)
    return sol.y[:d].T


@pytest.mark.parametrize("scaling", ["none", "amplitude"])
def test_rollout_matches_reference_ode_solution(scaling: str) -> None:
    dmp = random_dmp(np.random.default_rng(1), n_dims=2, tau=0.8, scaling=scaling)
    t, y = dmp.rollout(0.001)
    ref = reference_solution(dmp, t)
    assert np.max(np.abs(y - ref) / np.ptp(ref, axis=0)) <= 2e-5


def test_no_phase_lead_regression() -> None:
    """movement_primitives' RK4 reads the phase one step ahead, so its error is O(dt); ours
    (exact LTI step with first-order hold) is O(dt^2): halving dt divides the error by ~4."""
    dmp = random_dmp(np.random.default_rng(2), n_dims=2)
    errors = []
    for dt in (0.004, 0.002):
        t, y = dmp.rollout(dt)
        errors.append(np.max(np.abs(y - reference_solution(dmp, t))))
    assert 3.5 <= errors[0] / errors[1] <= 4.5


def test_zero_weights_is_the_critically_damped_attractor() -> None:
    start, goal, tau = np.array([0.3, -2.0]), np.array([1.0, 1.0]), 1.5
    dmp = DMP(np.zeros((10, 2)), start, goal, tau)
    t, y = dmp.rollout(0.001)
    u = (t / tau)[:, None]
    # (A.38)-(A.39) with F = 0, az = 48, bz = 12: double pole at -24 in normalised time.
    expected = goal + (start - goal) * (1 + 24 * u) * np.exp(-24 * u)
    np.testing.assert_allclose(y, expected, atol=1e-9)
    assert np.all(np.abs(y[-1] - goal) < 1e-4)


def test_goal_reached_and_converges_when_run_longer() -> None:
    t, y = demo(n_dims=4)
    dmp = DMP.fit(t, y, 20)
    end = dmp.rollout_states(0.001)
    assert np.max(np.abs(end.y[-1] - dmp.goal_)) <= 1e-4 * np.max(np.ptp(y, axis=0))
    # After tau the forcing term decays with the phase, x = exp(-alpha_x t / tau).
    long = dmp.rollout_states(0.001, run_time=8.0)
    assert long.t[-1] == pytest.approx(8.0)
    assert np.max(np.abs(long.y[-1] - dmp.goal_)) <= 1e-6
    assert np.max(np.abs(long.yd[-1])) <= 1e-5


def test_rollout_states_are_consistent() -> None:
    dmp = random_dmp(np.random.default_rng(4))
    traj = dmp.rollout_states(1e-4)
    assert isinstance(traj, Trajectory)
    assert traj.n_samples == 10001 and traj.n_dims == 3
    scale = np.max(np.abs(traj.ydd))
    np.testing.assert_allclose(np.gradient(traj.y, traj.t, axis=0, edge_order=2), traj.yd,
                               atol=1e-6 * scale)
    np.testing.assert_allclose(np.gradient(traj.yd, traj.t, axis=0, edge_order=2), traj.ydd,
                               atol=1e-5 * scale)
    np.testing.assert_array_equal(traj.yd[0], 0.0)


def test_rollout_time_grid_when_tau_is_not_a_multiple_of_dt() -> None:
    dmp = random_dmp(np.random.default_rng(5), tau=1.0)
    t, _ = dmp.rollout(0.003)
    assert t.size == 334 and t[-1] == pytest.approx(0.999)
    np.testing.assert_allclose(np.diff(t), 0.003)
    t, _ = dmp.rollout(0.1)
    assert t.size == 11 and t[-1] == pytest.approx(1.0)


# --- forcing term and amplitude scaling ---------------------------------------------------

def test_forcing_matches_kernel_formula() -> None:
    dmp = random_dmp(np.random.default_rng(6), scaling="amplitude")
    x = np.linspace(0.05, 1.0, 17)
    c = basis_centres(dmp.n_weights, dmp.alpha_x)
    psi = np.exp(-basis_widths(c) * (x[:, None] - c) ** 2)
    expected = (dmp.goal_ - dmp.start_) * (psi @ dmp.weights_) / psi.sum(1)[:, None] * x[:, None]
    np.testing.assert_allclose(dmp.forcing(x), expected, rtol=1e-12, atol=1e-9)


@SETTINGS
@given(st.floats(-3.0, 3.0).filter(lambda a: abs(a) > 0.05))
def test_amplitude_scaling_scales_the_shape(factor: float) -> None:
    t, y = demo(n_dims=2, seed=7)
    dmp = DMP.fit(t, y, 15, scaling="amplitude")
    goal = dmp.start_ + factor * (dmp.goal_ - dmp.start_)
    _, y_new = dmp.retarget(goal=goal).rollout(0.001)
    _, y_old = dmp.rollout(0.001)
    np.testing.assert_allclose(y_new - dmp.start_, factor * (y_old - dmp.start_), atol=1e-9)


def test_amplitude_and_none_reproduce_alike_but_weights_differ() -> None:
    t, y = demo(n_dims=3, seed=8)
    a = DMP.fit(t, y, 30, scaling="amplitude")
    n = DMP.fit(t, y, 30, scaling="none")
    np.testing.assert_allclose(a.rollout()[1], n.rollout()[1], atol=1e-6)
    np.testing.assert_allclose(a.weights_ * (a.goal_ - a.start_), n.weights_, rtol=1e-6)


def test_amplitude_refuses_goal_at_start_but_none_fits() -> None:
    t = np.linspace(0.0, 1.0, 501)
    y = minimum_jerk(t, np.zeros(2), np.ones(2), 1.0)
    y[:, 0] = np.sin(np.pi * t) ** 2  # returns to its start, at rest at both ends
    with pytest.raises(SkillsError, match="scaling='none'"):
        DMP.fit(t, y, 20, scaling="amplitude")
    dmp = DMP.fit(t, y, 40)
    assert rmse_relative(dmp.rollout(0.002)[1], y) <= 1e-4


# --- retargeting and temporal scaling -----------------------------------------------------

@SETTINGS
@given(st.sampled_from([0.5, 2.0, 4.0, 0.25]), st.integers(0, 10**6))
def test_duration_scales_time_exactly(factor: float, seed: int) -> None:
    dmp = random_dmp(np.random.default_rng(seed))
    _, y1 = dmp.rollout(0.002)
    t2, y2 = dmp.retarget(duration=factor * dmp.duration_).rollout(factor * 0.002)
    np.testing.assert_allclose(t2, factor * np.arange(y1.shape[0]) * 0.002, rtol=1e-12)
    np.testing.assert_allclose(y2, y1, rtol=0, atol=1e-12)


def test_slower_rollout_at_same_dt_is_the_subsampled_original() -> None:
    t, y = demo(n_dims=3, seed=9)
    dmp = DMP.fit(t, y, 20)
    _, y1 = dmp.rollout(0.001)
    _, y2 = dmp.retarget(duration=2.0).rollout(0.001)
    assert np.linalg.norm(y1 - y2[::2]) / y1.shape[0] < 1e-6


@SETTINGS
@given(st.integers(0, 10**6))
def test_retarget_start_and_goal(seed: int) -> None:
    rng = np.random.default_rng(seed)
    t, y = demo(n_dims=3, seed=seed % 100)
    dmp = DMP.fit(t, y, 20)
    start, goal = rng.normal(size=3), rng.normal(size=3)
    new = dmp.retarget(start=start, goal=goal)
    np.testing.assert_array_equal(new.weights_, dmp.weights_)
    _, y_new = new.retarget(duration=1.0).rollout(0.001, run_time=8.0)
    np.testing.assert_array_equal(y_new[0], start)
    np.testing.assert_allclose(y_new[-1], goal, atol=1e-5)


# --- control loop -------------------------------------------------------------------------

@SETTINGS
@given(st.integers(0, 10**6), st.sampled_from([0.001, 0.002, 0.01, 0.0037]),
       st.sampled_from(["none", "amplitude"]))
def test_stepper_matches_rollout_sample_for_sample(seed: int, dt: float, scaling: str) -> None:
    dmp = random_dmp(np.random.default_rng(seed), n_dims=4, tau=0.7, scaling=scaling)
    t, y = dmp.rollout(dt, run_time=1.0)
    yd = dmp.rollout_states(dt, run_time=1.0).yd
    stepper = dmp.stepper(dt)
    assert isinstance(stepper, DMPStepper)
    np.testing.assert_array_equal(stepper.y, y[0])
    steps, done = [], []
    for _ in range(1, t.size):
        steps.append(stepper.step())
        done.append(stepper.done)
    np.testing.assert_allclose([s[0] for s in steps], y[1:], rtol=0, atol=1e-10)
    np.testing.assert_allclose([s[1] for s in steps], yd[1:], rtol=0, atol=1e-8)
    np.testing.assert_array_equal(done, t[1:] >= 0.7 - 1e-9)
    assert stepper.t == pytest.approx(t[-1])
    assert stepper.x == pytest.approx(np.exp(-dmp.alpha_x * t[-1] / 0.7))


def test_stepper_reset_and_measured_position() -> None:
    dmp = random_dmp(np.random.default_rng(11))
    stepper = dmp.stepper(0.001)
    first = [stepper.step()[0] for _ in range(5)]
    stepper.reset()
    assert stepper.k == 0 and not stepper.done
    np.testing.assert_array_equal(stepper.step()[0], first[0])
    # Feeding back the open-loop positions leaves the trajectory unchanged ...
    stepper.reset()
    y = stepper.y
    for k in range(5):
        y, _ = stepper.step(y_measured=y)
        np.testing.assert_allclose(y, first[k], atol=1e-12)
    # ... while a measured offset moves the state.
    y_off, _ = stepper.step(y_measured=y + 0.1)
    assert np.all(np.abs(y_off - dmp.stepper(0.001).y) > 0.0)
    with pytest.raises(ShapeError):
        stepper.step(y_measured=np.zeros(2))
    with pytest.raises(NonFiniteError):
        stepper.step(y_measured=np.full(3, np.nan))


def test_stepper_step_returns_fresh_arrays() -> None:
    stepper = random_dmp(np.random.default_rng(12)).stepper(0.001)
    y1, yd1 = stepper.step()
    y1_copy, yd1_copy = y1.copy(), yd1.copy()
    stepper.step()
    np.testing.assert_array_equal(y1, y1_copy)
    np.testing.assert_array_equal(yd1, yd1_copy)


# --- serialisation ------------------------------------------------------------------------

@SETTINGS
@given(st.integers(0, 10**6), st.sampled_from(["none", "amplitude"]))
def test_to_dict_round_trip_is_exact(seed: int, scaling: str) -> None:
    rng = np.random.default_rng(seed)
    dmp = DMP(rng.normal(size=(7, 2)), rng.normal(size=2), rng.normal(size=2),
              float(rng.uniform(0.1, 5)), alpha_z=float(rng.uniform(10, 50)),
              beta_z=float(rng.uniform(2, 12)), alpha_x=float(rng.uniform(1, 4)),
              scaling=scaling)  # type: ignore[arg-type]
    d = json.loads(json.dumps(dmp.to_dict()))
    assert d["kind"] == "dmp"
    back = DMP.from_dict(d)
    np.testing.assert_array_equal(back.weights_, dmp.weights_)
    np.testing.assert_array_equal(back.start_, dmp.start_)
    np.testing.assert_array_equal(back.goal_, dmp.goal_)
    assert back.to_dict() == dmp.to_dict()
    np.testing.assert_array_equal(back.rollout(0.01)[1], dmp.rollout(0.01)[1])


def test_from_dict_rejects_other_kinds_and_missing_keys() -> None:
    d = DMP(np.zeros((3, 1)), [0.0], [1.0], 1.0).to_dict()
    with pytest.raises(SkillsError, match="kind 'dmp'"):
        DMP.from_dict({**d, "kind": "aldmp"})
    with pytest.raises(SkillsError, match="missing"):
        DMP.from_dict({k: v for k, v in d.items() if k != "goal"})


# --- bad input ----------------------------------------------------------------------------

T_OK = np.linspace(0.0, 1.0, 50)
Y_OK = np.column_stack([T_OK, T_OK**2])


@pytest.mark.parametrize(("t", "y", "kwargs", "error", "match"), [
    (T_OK, Y_OK[:, :, None], {}, ShapeError, "shape"),
    (T_OK[:, None], Y_OK, {}, ShapeError, "shape"),
    (T_OK[:-1], Y_OK, {}, ShapeError, "shape"),
    (T_OK, np.where(T_OK[:, None] > 0.5, np.nan, Y_OK), {}, NonFiniteError, "finite"),
    (np.where(T_OK > 0.9, np.inf, T_OK), Y_OK, {}, NonFiniteError, "finite"),
    (T_OK[::-1], Y_OK, {}, TimeError, "increasing"),
    (np.r_[T_OK[:10], T_OK[9:-1]], Y_OK, {}, TimeError, "increasing"),
    (T_OK, Y_OK, {"n_weights": 60}, TooFewSamplesError, "at least 60"),
    (T_OK[:2], Y_OK[:2], {"n_weights": 1}, TooFewSamplesError, "at least 3"),
    (T_OK, Y_OK, {"n_weights": 0}, ShapeError, "n_weights"),
    (T_OK, Y_OK, {"n_weights": 2.5}, ShapeError, "n_weights"),
    (T_OK, Y_OK, {"scaling": "goal"}, UnknownOptionError, "'amplitude', 'none'"),
    (T_OK, Y_OK, {"alpha_z": -1.0}, TimeError, "alpha_z"),
    (T_OK, Y_OK, {"regularization": -1.0}, SkillsError, "regularization"),
    (T_OK, "abc", {}, ShapeError, "numeric"),
])
def test_fit_rejects_bad_input(t: object, y: object, kwargs: dict[str, object],
                               error: type[Exception], match: str) -> None:
    with pytest.raises(error, match=match):
        DMP.fit(t, y, **kwargs)  # type: ignore[arg-type]


@pytest.mark.parametrize(("args", "kwargs", "error"), [
    ((np.zeros(3), [0.0], [1.0], 1.0), {}, ShapeError),
    ((np.zeros((0, 1)), [0.0], [1.0], 1.0), {}, ShapeError),
    ((np.zeros((3, 2)), [0.0], [1.0, 1.0], 1.0), {}, ShapeError),
    ((np.zeros((3, 2)), [0.0, 0.0], [1.0, np.inf], 1.0), {}, NonFiniteError),
    ((np.zeros((3, 1)), [0.0], [1.0], 0.0), {}, TimeError),
    ((np.zeros((3, 1)), [0.0], [1.0], np.nan), {}, TimeError),
    ((np.zeros((3, 1)), [0.0], [1.0], 1.0), {"scaling": "Amplitude"}, UnknownOptionError),
])
def test_constructor_rejects_bad_input(args: tuple[object, ...], kwargs: dict[str, object],
                                       error: type[Exception]) -> None:
    with pytest.raises(error):
        DMP(*args, **kwargs)  # type: ignore[arg-type]


def test_rollout_and_stepper_reject_bad_steps() -> None:
    dmp = DMP(np.zeros((3, 1)), [0.0], [1.0], 1.0)
    for dt in (0.0, -0.001, np.nan):
        with pytest.raises(TimeError):
            dmp.rollout(dt)
        with pytest.raises(TimeError):
            dmp.stepper(dt)
    with pytest.raises(TimeError, match="smaller dt"):
        dmp.rollout(2.0)
    with pytest.raises(TimeError, match="run_time"):
        dmp.rollout(0.01, run_time=-1.0)
    with pytest.raises(ShapeError):
        dmp.retarget(goal=[1.0, 2.0])
    with pytest.raises(ShapeError):
        dmp.forcing(np.ones((2, 2)))


def test_start_velocity_is_the_initial_state_of_rollout_and_stepper() -> None:
    """3.3.4 / issue 14: a DMP can start moving (z(0) = tau ydot(0) in (A.38)-(A.39))."""
    t = np.linspace(0.0, 1.0, 1001)
    y = np.stack([0.2 + 0.5 * t + 0.3 * t**2, np.sin(t)], axis=1)      # moving at t = 0
    rest = DMP.fit(t, y, 30)
    moving = DMP.fit(t, y, 30, start="demonstrated")
    np.testing.assert_allclose(moving.start_velocity_, [0.5, 1.0], atol=1e-6)
    assert rest.start_velocity_.tolist() == [0.0, 0.0]
    err_rest = np.abs(rest.rollout(0.001)[1] - y).max()
    err_moving = np.abs(moving.rollout(0.001)[1] - y).max()
    assert err_moving < 1e-4 < err_rest
    stepper = moving.stepper(0.001)
    np.testing.assert_allclose(stepper.yd, moving.start_velocity_)
    ys = np.array([stepper.step()[0] for _ in range(1000)])
    np.testing.assert_allclose(ys, moving.rollout(0.001)[1][1:], atol=1e-12)
    d = moving.to_dict()
    assert d["start_velocity"] == moving.start_velocity_.tolist()
    assert "start_velocity" not in rest.to_dict()                 # old payloads unchanged
    assert DMP.from_dict(d).start_velocity_.tolist() == d["start_velocity"]
    assert moving.retarget(goal=[1.0, 1.0]).start_velocity_.tolist() == d["start_velocity"]
    with pytest.raises(ShapeError):
        DMP(moving.weights_, moving.start_, moving.goal_, 1.0, start_velocity=[1.0])
    with pytest.raises(UnknownOptionError):
        DMP.fit(t, y, 30, start="moving")  # type: ignore[arg-type]
