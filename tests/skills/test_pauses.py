"""Pauses, standstills and noise in human demonstrations (skills.pauses, 3.3.1; issue 14).

The central property: whatever a demonstrator does between the ends -- stop, hesitate, slow
down, tremble -- what :func:`remove_standstills` returns, :meth:`ALDMP.fit` accepts."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from skills.aldmp import ALDMP
from skills.arclength import speeds_and_arc_length
from skills.errors import (
    PauseError,
    ShapeError,
    SkillsError,
    TimeError,
    TooFewSamplesError,
    UnknownOptionError,
)
from skills.family import SkillFamily
from skills.pauses import (
    PAUSE_SPEED_FRACTION,
    RETIME_MARGIN,
    find_pauses,
    remove_standstills,
    split_at_pauses,
    standstill_removal,
)

SETTINGS = settings(max_examples=40, deadline=None)


def minimum_jerk(u: np.ndarray) -> np.ndarray:
    return 10 * u**3 - 15 * u**4 + 6 * u**5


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


def test_fit_refuses_a_pause_and_names_its_time_and_the_options() -> None:
    t, y = paused_demo()
    with pytest.raises(PauseError, match=r"t = 0\.7\d* s to 1\.2\d* s; pass pauses='remove'.*"
                       r"ALDMP.fit_segments\(t, y\)"):
        ALDMP.fit(t, y)
    with pytest.raises(PauseError, match=r"splits into 2 segments \(0-0\.7\d* s, 1\.2\d*-2 s\)"):
        ALDMP.fit(t, y, pauses="split")
    first, second = ALDMP.fit_segments(t, y)
    np.testing.assert_array_equal(first.start_, y[0])
    np.testing.assert_array_equal(second.goal_, y[-1])
    assert first.duration_ + second.duration_ < t[-1] - 0.4
    (whole,) = ALDMP.fit_segments(t[t < 0.7], y[t < 0.7])
    assert whole.to_dict() == ALDMP.fit(t[t < 0.7], y[t < 0.7], pauses="split").to_dict()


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
def human_demo(seed: int, n_dims: int, rate: float, n_dwells: int, n_slow: int, noise: float
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A regular random path (no reversal) demonstrated with minimum-jerk timing, with
    ``n_dwells`` standstills (0.1-0.5 s) and ``n_slow`` slow stretches (speed cut 30-1000
    times for 0.1-0.4 s) at random places in the middle, sampled at ``rate`` Hz, with white
    noise. Returns t, y and the noise-free speed at the samples."""
    rng = np.random.default_rng(seed)
    tm = rng.uniform(1.0, 3.0)                       # motion time
    # real time as a function of motion time: dwells add time, slow stretches stretch it
    tau = np.linspace(0.0, tm, 20001)
    dtdtau = np.ones_like(tau)
    extra = np.zeros_like(tau)
    for _ in range(n_slow):
        a = rng.uniform(0.15, 0.75) * tm
        cut = rng.uniform(30.0, 1000.0)
        w = max(rng.uniform(0.1, 0.4) / cut, 3 * tm / tau.size)     # motion time it covers
        dtdtau[(tau >= a) & (tau <= a + w)] = cut
    t_of_tau = np.concatenate([[0.0], np.cumsum(0.5 * (dtdtau[1:] + dtdtau[:-1])
                                                  * np.diff(tau))])
    for _ in range(n_dwells):
        extra += np.where(tau >= rng.uniform(0.2, 0.8) * tm, rng.uniform(0.1, 0.5), 0.0)
    t_of_tau = t_of_tau + extra
    keep = np.concatenate([[True], np.diff(t_of_tau) > 0])
    t = np.arange(0.0, t_of_tau[-1], 1.0 / rate)
    tq = np.interp(t, t_of_tau[keep], tau[keep])
    p = minimum_jerk(tq / tm)
    c = rng.normal(size=n_dims)
    c *= 0.3 / np.linalg.norm(c)
    k = rng.integers(1, 4, size=n_dims)
    amp = rng.uniform(-1.0, 1.0, size=n_dims) * 0.3 / (np.pi * k * np.sqrt(n_dims)) * 0.5
    y = p[:, None] * c + amp * np.sin(np.pi * k * p[:, None])
    speed = np.linalg.norm(np.gradient(y, t, axis=0), axis=1)
    return t, y + rng.normal(0.0, noise, y.shape), speed


@SETTINGS
@given(seed=st.integers(0, 2**31 - 1), n_dims=st.integers(1, 4),
       rate=st.sampled_from([250.0, 500.0, 1000.0]), n_dwells=st.integers(0, 2),
       n_slow=st.integers(0, 2), noise=st.sampled_from([0.0, 5e-5, 1e-4]))
def test_what_removal_returns_the_fit_accepts(seed: int, n_dims: int, rate: float,
                                             n_dwells: int, n_slow: int, noise: float) -> None:
    t, y, _ = human_demo(seed, n_dims, rate, n_dwells, n_slow, noise)
    t2, y2, removed = remove_standstills(t, y)
    assert find_pauses(t2, y2) == []
    model = ALDMP.fit(t2, y2)                            # never a PauseError
    assert ALDMP.fit(t, y, pauses="remove").to_dict() == model.to_dict()
    assert removed == pytest.approx(t[-1] - t[0] - t2[-1])
    np.testing.assert_array_equal(y2[[0, -1]], y[[0, -1]])
    assert t2[0] == 0.0 and np.all(np.diff(t2) > 0.0)


@SETTINGS
@given(seed=st.integers(0, 2**31 - 1), n_dims=st.integers(1, 4), n_dwells=st.integers(1, 2),
       n_slow=st.integers(0, 2))
def test_removal_keeps_every_point_where_the_demonstrator_moved(seed: int, n_dims: int,
                                                               n_dwells: int,
                                                               n_slow: int) -> None:
    t, y, speed = human_demo(seed, n_dims, 500.0, n_dwells, n_slow, 0.0)
    index, t2 = standstill_removal(t, y)
    moving = np.flatnonzero(speed > 2 * RETIME_MARGIN * PAUSE_SPEED_FRACTION * speed.max())
    assert np.isin(moving, index).all()                   # every sample of real motion
    # ... and each keeps its own time step, so the motion keeps its speeds
    pos = np.searchsorted(index, moving[moving > 0])
    np.testing.assert_allclose(np.diff(t2)[pos - 1], np.diff(t)[moving[moving > 0] - 1],
                               rtol=0, atol=1e-12)
    # the dwells are gone: the removed time is at least the time spent standing still
    still = np.sum(np.diff(t)[(speed[1:] == 0.0) & (speed[:-1] == 0.0)])
    assert t[-1] - t2[-1] >= still - 1e-9


@SETTINGS
@given(seed=st.integers(0, 2**31 - 1), n_dims=st.integers(1, 4),
       noise=st.sampled_from([5e-5, 1e-4]))
def test_noise_makes_no_pause_and_removal_changes_nothing_regular(seed: int, n_dims: int,
                                                                 noise: float) -> None:
    t, y, _ = human_demo(seed, n_dims, 1000.0, 0, 0, noise)
    assert find_pauses(t, y) == []
    regular = ALDMP.fit(t, y)
    # only the rests at the ends, where the motion is within 3 noise deviations of the
    # start or the goal, are cut
    assert ALDMP.fit(t, y, pauses="remove").length_ == pytest.approx(regular.length_,
                                                                     rel=3e-3)


def test_regular_demonstration_is_left_as_it_is() -> None:
    t = np.linspace(0.0, 1.5, 150)
    y = np.outer(minimum_jerk(t / 1.5), [0.6, 0.3, -0.4])
    t2, y2, removed = remove_standstills(t, y)
    assert removed == 0.0
    np.testing.assert_array_equal(t2, t)
    np.testing.assert_array_equal(y2, y)
    assert ALDMP.fit(t, y, pauses="remove").to_dict() == ALDMP.fit(t, y).to_dict()


def test_keyboard_presses_become_a_regular_curve_for_the_aldmp() -> None:
    """Regression (the TUI fitted keyboard-guided recordings only after cutting the waits):
    three minimum-jerk presses with rests between them and at both ends."""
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
    t3, _, again = remove_standstills(t2, y2)
    assert again < 0.05 and t3.size <= t2.size


def test_a_reversal_is_no_standstill_and_stays_a_pause() -> None:
    t = np.linspace(0.0, 2.0, 401)
    y = np.outer(np.sin(0.5 * np.pi * t), [1.0, 0.5])         # there and back
    t2, y2, _ = remove_standstills(t, y)
    assert len(find_pauses(t2, y2)) == 1
    with pytest.raises(PauseError, match="even with the standstills cut out: the demonstration "
                       "reverses its direction there; .*fit_segments"):
        ALDMP.fit(t, y, pauses="remove")
    assert len(ALDMP.fit_segments(t, y)) == 2


def handwriting(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Synthetic stand-in for the recorded handwriting of issue 14: 2-D, 1000 samples over
    4 s, the pen nearly stopping from 2.45 s to 3.13 s, hand tremor (8.3 and 7.1 Hz, 10 um)
    and 20 um of sensor noise. Units: m."""
    t = np.linspace(0.0, 4.0, 1000)
    rate = np.sin(np.pi * t / 4.0) ** 2 + 0.3 * np.sin(np.pi * t / 4.0)
    ramp = np.clip(np.minimum(t - 2.40, 3.18 - t) / 0.05, 0.0, 1.0)
    rate = rate * (1.0 - 0.995 * ramp)                  # 0.5 % of the speed at 2.45-3.13 s
    p = np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * np.diff(t))])
    p /= p[-1]
    xy = np.stack([0.08 * p + 0.015 * np.sin(4 * np.pi * p),
                   0.03 * np.sin(2 * np.pi * p) + 0.01 * (1 - np.cos(3 * np.pi * p))], axis=1)
    xy += 1e-5 * np.stack([np.sin(2 * np.pi * 8.3 * t + 0.4), np.cos(2 * np.pi * 7.1 * t)], 1)
    return t, xy + rng.normal(0.0, 2e-5, xy.shape)


def test_handwriting_with_a_slow_section_fits_with_pauses_removed() -> None:
    """Regression (issue 14): fit(remove_pauses(t, y)) raised PauseError on a handwriting
    demonstration with a slow section at 2.45-3.13 s."""
    t, y = handwriting(np.random.default_rng(14))
    ((begin, end),) = find_pauses(t, y)
    assert begin == pytest.approx(2.45, abs=0.03) and end == pytest.approx(3.13, abs=0.03)
    with pytest.raises(PauseError, match=r"t = 2\.4\d* s to 3\.1\d* s"):
        ALDMP.fit(t, y)
    model = ALDMP.fit(t, y, pauses="remove")
    assert model.duration_ == pytest.approx(4.0 - 0.68, abs=0.1)  # the slow section cut out
    t2, y2, removed = remove_standstills(t, y)
    assert ALDMP.fit(t2, y2).to_dict() == model.to_dict() and removed > 0.6
    # the path still goes through the slow section's points (its start and end)
    _, path = model.path(2000)
    for k in (np.argmin(abs(t - 2.45)), np.argmin(abs(t - 3.13))):
        assert np.min(np.linalg.norm(path - y[k], axis=1)) < 3e-4


def test_family_and_cartesian_dmp_take_the_same_option() -> None:
    t, y, _ = human_demo(5, 3, 500.0, 1, 0, 0.0)
    t2, y2, _ = remove_standstills(t, y)
    demos = [(t, y * s) for s in (0.8, 1.0, 1.2)]
    with pytest.raises(PauseError, match="In demonstration 0"):
        SkillFamily.fit(demos, [[0.8], [1.0], [1.2]])
    fam = SkillFamily.fit(demos, [[0.8], [1.0], [1.2]], pauses="remove")
    assert fam.primitives_[1].to_dict() == ALDMP.fit(t2, y2).to_dict()
    with pytest.raises(UnknownOptionError, match="pauses"):
        SkillFamily.fit(demos, [[0.8], [1.0], [1.2]], pauses="split")  # type: ignore[arg-type]
    from skills.cartesian_dmp import CartesianDMP

    poses = np.column_stack([y, np.ones(t.size), np.zeros((t.size, 3))])
    kept = CartesianDMP.fit(t, poses)
    cut = CartesianDMP.fit(t, poses, pauses="remove")
    assert cut.duration_ == pytest.approx(t2[-1]) and cut.duration_ < kept.duration_ - 0.09


def test_standstill_edge_cases_and_errors() -> None:
    t = np.linspace(0.0, 1.0, 11)
    still = np.ones((11, 2))
    t2, y2, removed = remove_standstills(t, still)      # nothing moves: nothing to cut
    np.testing.assert_array_equal(t2, t)
    assert removed == 0.0 and y2.shape == (11, 2)
    t2, y1, _ = remove_standstills(t, np.r_[np.zeros(5), np.linspace(0, 1, 6)])
    assert y1.ndim == 1 and y1.size == t2.size == 6     # 1-D in, 1-D out; the rest cut
    assert PAUSE_SPEED_FRACTION == 0.02
    with pytest.raises(SkillsError):
        remove_standstills(t, still, speed_fraction=1.0)
    with pytest.raises(TimeError):
        remove_standstills(t[::-1], still)
    with pytest.raises(ShapeError):
        remove_standstills(t, still[:-1])
    with pytest.raises(UnknownOptionError, match="pauses"):
        ALDMP.fit(t, np.linspace(0, 1, 11), 5, 5, pauses="cut")  # type: ignore[arg-type]
    tt = np.linspace(0.0, 1.0, 30)
    yy = np.r_[np.linspace(0, 1, 10), np.ones(10), np.linspace(1, 2, 10)]
    with pytest.raises(TooFewSamplesError, match="after cutting the standstills out"):
        ALDMP.fit(tt, yy, 25, 25, pauses="remove")
    assert speeds_and_arc_length(tt, yy[:, None])[1][-1] > 0.0


def test_a_keyboard_staircase_closed_by_a_sample_one_nanosecond_later_fits() -> None:
    """Regression (console recording): presses move a joint in steps with holds between, and
    the recorder closes with a sample 1 ns after the last one. Removing the standstills must
    not give the last step a 1 ns duration (the AL-DMP's speed profile then blew the roll-out
    up to -4037 rad)."""
    from skills import ALDMP

    q = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
    t, y, now = [], [], 0.0
    for joint, presses in ((0, 6), (1, 4)):
        for _ in range(presses):
            for k in range(4):                      # a press moves over 2 samples, then holds
                if k < 2:
                    q[joint] += (0.008 if k == 0 else 0.004)
                t.append(now)
                y.append(q.copy())
                now += 0.04
    t.append(now - 0.04 + 1e-9)
    y.append(q.copy())
    t_arr, y_arr = np.array(t), np.array(y)
    removed_t, _, _ = remove_standstills(t_arr, y_arr)
    assert np.min(np.diff(removed_t)) >= 0.02 - 1e-12
    model = ALDMP.fit(t_arr, y_arr, 20, 20, pauses="remove")
    _, rollout = model.rollout(0.01)
    np.testing.assert_allclose(rollout[-1], y_arr[-1], atol=1e-2)
    assert np.abs(rollout).max() < 3.0
