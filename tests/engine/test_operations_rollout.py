"""Rolling stored skills out (engine.operations.rollout): sample counts are bounded before any
sample is made (issue 16, item 2), with the limit and a step that works in the message."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from engine.errors import BadInput
from engine.operations.rollout import MAX_ROLLOUT_SAMPLES, duration_of, reproduce
from engine.store import Skill
from skills import DMP
from skills.ptp import minimum_jerk


def _dmp_skill(duration: float = 2.0) -> Skill:
    t = np.linspace(0.0, duration, 101)
    y = minimum_jerk(np.zeros(2), np.array([0.3, -0.2]), duration, t).y
    return Skill.from_object("reach", DMP.fit(t, y, 10))


def _ptp(v_max: float, a_max: float = 1.0) -> Skill:
    return Skill("move", "ptp", {"kind": "ptp", "space": "joint", "goal": [1.0] * 7,
                                 "start": [0.0] * 7, "profile": "trapezoidal",
                                 "v_max": v_max, "a_max": a_max})


@pytest.mark.parametrize("dt", [1e-9, 1e-300, 5e-324])
def test_too_fine_a_step_is_refused_with_a_step_that_works(dt: float) -> None:
    skill = _dmp_skill()
    with pytest.raises(BadInput, match=f"more than the limit of {MAX_ROLLOUT_SAMPLES:,}") as e:
        reproduce(skill, dt)
    suggested = float(str(e.value).split("use --dt ")[1].split()[0])
    t, y, _ = reproduce(skill, suggested * 1.01)
    assert t.size <= MAX_ROLLOUT_SAMPLES + 1


@pytest.mark.parametrize("dt", [0.0, -1.0, float("nan"), float("inf")])
def test_a_step_that_is_not_a_positive_number_is_refused(dt: float) -> None:
    with pytest.raises(BadInput, match="dt > 0"):
        reproduce(_dmp_skill(), dt)


def test_a_ptp_move_with_absurd_limits_is_refused_before_sampling() -> None:
    with pytest.raises(BadInput, match="limits are too small: re-teach it"):
        reproduce(_ptp(1e-300), 0.001)
    t, _, _ = reproduce(_ptp(1.0), 0.001)
    assert t.size == pytest.approx(duration_of(_ptp(1.0)) / 0.001, rel=0.01)  # type: ignore[operator]


@settings(max_examples=30, deadline=None)
@given(v=st.floats(0.05, 5.0), a=st.floats(0.05, 5.0))
def test_the_duration_bound_is_the_trapezoid_one(v: float, a: float) -> None:
    skill = _ptp(v, a)
    t, _, _ = reproduce(skill, 0.01)
    estimate = duration_of(skill)
    assert estimate is not None and t[-1] <= estimate + 0.011
