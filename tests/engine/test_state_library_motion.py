"""Motion states of the library against the scripted fake cell: every outcome path."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from _state_library_harness import (
    drive,
    journal_of,
    make_context,
    put,
    run_ticks,
    store_of,
)

from engine.behaviours.library import (
    STATE_TYPES,
    MoveCartesianPose,
    MoveJointPose,
    PlaySkill,
    PtpMove,
)
from engine.behaviours.state import State
from engine.capabilities import FaultInjector
from engine.errors import BadInput, NotFound
from engine.store import Skill
from skills import ALDMP, DMP, CartesianDMP, SkillFamily
from skills.ptp import minimum_jerk, minimum_jerk_pose

Q_HOME = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
POSE_HOME = np.array([0.8, 0.0, 0.5, 0.0, 1.0, 0.0, 0.0])


def _q(ctx: object) -> np.ndarray:
    return np.asarray(ctx.cell.arm.state().q)  # type: ignore[attr-defined]


def _pose(ctx: object) -> np.ndarray:
    return np.asarray(ctx.cell.arm.state().tool_pose)  # type: ignore[attr-defined]


def test_registry_is_plain_data_with_failed_everywhere() -> None:
    assert len(STATE_TYPES) >= 18
    for name, cls in STATE_TYPES.items():
        assert issubclass(cls, State), name
        assert cls.outcomes()[-1] == "failed"
        assert "Outcomes" in (cls.__doc__ or ""), f"{name} does not document its outcomes"
        for outcome in cls.outcomes():
            assert f"``{outcome}``" in (cls.__doc__ or ""), f"{name}: {outcome} undocumented"
        for arg, spec in cls.ARGS.items():
            if spec.type == "skill":
                assert spec.kinds, f"{name}.{arg} declares no skill kinds"


@pytest.mark.parametrize("profile", ["trapezoidal", "minimum_jerk"])
def test_move_joint_pose_reaches_goal(tmp_path: Path, profile: str) -> None:
    ctx = make_context(tmp_path)
    goal = Q_HOME + np.array([0.2, -0.1, 0.1, 0.2, -0.1, 0.1, 0.3])
    put(ctx, "above", "joint_pose", {"q": goal.tolist()})
    t0 = ctx.cell.clock.now()
    out = drive(MoveJointPose("go", {"skill": "above", "profile": profile}), ctx)
    assert out == "done"
    np.testing.assert_allclose(_q(ctx), goal, atol=1e-6)
    assert ctx.cell.clock.now() - t0 > 0.3       # it took time, through the clock
    used = journal_of(ctx).of("skill_used")
    assert used == [{"name": "above", "version": 1, "skill_kind": "joint_pose"}]


def test_move_joint_pose_at_goal_is_done_at_once(tmp_path: Path) -> None:
    ctx = make_context(tmp_path)
    put(ctx, "home", "joint_pose", {"q": Q_HOME.tolist()})
    assert run_ticks(MoveJointPose("go", {"skill": "home"}), ctx, 1) == "done"


def test_move_joint_pose_wrong_size_fails_with_reason(tmp_path: Path) -> None:
    ctx = make_context(tmp_path)
    put(ctx, "short", "joint_pose", {"q": [0.0, 0.1, 0.2]})
    assert drive(MoveJointPose("go", {"skill": "short"}), ctx) == "failed"
    (rec,) = journal_of(ctx).of("state_failed")
    assert "3 joint values" in rec["error"] and rec["state"] == "go"


def test_move_joint_pose_outside_limits_fails_with_device_reason(tmp_path: Path) -> None:
    ctx = make_context(tmp_path)
    put(ctx, "far", "joint_pose", {"q": (Q_HOME + np.array([0, 0, 0, 3.0, 0, 0, 0])).tolist()})
    assert drive(MoveJointPose("go", {"skill": "far"}), ctx) == "failed"
    (rec,) = journal_of(ctx).of("state_failed")
    assert rec["device"] == "arm" and "limit" in rec["error"]
    np.testing.assert_allclose(_q(ctx), Q_HOME)  # nothing moved


def test_collision_during_move_fails(tmp_path: Path) -> None:
    ctx = make_context(tmp_path)
    put(ctx, "above", "joint_pose", {"q": (Q_HOME + 0.2).tolist()})
    assert isinstance(ctx.cell, FaultInjector)
    ctx.cell.inject_fault("collision")
    assert drive(MoveJointPose("go", {"skill": "above"}), ctx) == "failed"
    assert journal_of(ctx).of("state_failed")[0]["device"] == "arm"
    assert not ctx.cell.arm.state().moving


def test_setup_refuses_missing_skill_and_wrong_kind(tmp_path: Path) -> None:
    ctx = make_context(tmp_path)
    with pytest.raises(NotFound, match="not in the store"):
        MoveJointPose("go", {"skill": "nothing"}).setup(ctx)
    put(ctx, "p", "cartesian_pose", {"pose": POSE_HOME.tolist()})
    with pytest.raises(BadInput, match="accepts"):
        MoveJointPose("go", {"skill": "p"}).setup(ctx)


def test_preempt_stops_the_arm(tmp_path: Path) -> None:
    ctx = make_context(tmp_path)
    goal = Q_HOME + 0.3
    put(ctx, "above", "joint_pose", {"q": goal.tolist()})
    state = MoveJointPose("go", {"skill": "above", "v_max": 0.2})
    assert run_ticks(state, ctx, 20) is None
    assert ctx.cell.arm.state().moving
    progress = state.progress()
    assert progress is not None and 0.0 < progress < 1.0
    state.preempt(ctx)
    state.on_exit(ctx)
    q = _q(ctx)
    ctx.cell.clock.sleep(1.0)
    assert not ctx.cell.arm.state().moving
    np.testing.assert_allclose(_q(ctx), q)
    assert np.max(np.abs(q - goal)) > 0.1
    assert state.progress() is None


def test_forced_exit_cancels_the_motion(tmp_path: Path) -> None:
    ctx = make_context(tmp_path)
    put(ctx, "above", "joint_pose", {"q": (Q_HOME + 0.3).tolist()})
    state = MoveJointPose("go", {"skill": "above", "v_max": 0.2})
    run_ticks(state, ctx, 5)
    state.on_exit(ctx)           # an outcome forced by the operator: no preempt first
    ctx.cell.clock.sleep(0.5)
    assert not ctx.cell.arm.state().moving


def test_stopped_by_someone_else_is_failed(tmp_path: Path) -> None:
    ctx = make_context(tmp_path)
    put(ctx, "above", "joint_pose", {"q": (Q_HOME + 0.3).tolist()})
    state = MoveJointPose("go", {"skill": "above", "v_max": 0.2})
    assert run_ticks(state, ctx, 5) is None
    ctx.cell.arm.stop()
    ctx.cell.clock.sleep(0.01)
    assert state.tick(ctx, False) == "failed"
    assert "stopped" in journal_of(ctx).of("state_failed")[0]["error"]


def test_move_cartesian_pose_with_offset(tmp_path: Path) -> None:
    ctx = make_context(tmp_path)
    goal = np.array([0.7, 0.1, 0.4, 0.0, 1.0, 0.0, 0.0])
    put(ctx, "target", "cartesian_pose", {"pose": goal.tolist()})
    assert drive(MoveCartesianPose("go", {"skill": "target", "offset": [0, 0, 0.05]}),
                 ctx) == "done"
    np.testing.assert_allclose(_pose(ctx)[:3], goal[:3] + [0, 0, 0.05], atol=1e-6)
    assert drive(MoveCartesianPose("down", {"skill": "target"}), ctx) == "done"
    np.testing.assert_allclose(_pose(ctx)[:3], goal[:3], atol=1e-6)


def test_move_cartesian_bad_offset_fails(tmp_path: Path) -> None:
    ctx = make_context(tmp_path)
    put(ctx, "target", "cartesian_pose", {"pose": POSE_HOME.tolist()})
    assert drive(MoveCartesianPose("go", {"skill": "target", "offset": [1, 2]}), ctx) == "failed"


def test_move_cartesian_at_goal_is_done(tmp_path: Path) -> None:
    ctx = make_context(tmp_path)
    put(ctx, "here", "cartesian_pose", {"pose": _pose(ctx).tolist()})
    assert run_ticks(MoveCartesianPose("go", {"skill": "here"}), ctx, 1) == "done"


def test_move_cartesian_unreachable_fails(tmp_path: Path) -> None:
    ctx = make_context(tmp_path)
    put(ctx, "far", "cartesian_pose", {"pose": [5.0, 0.0, 0.5, 0.0, 1.0, 0.0, 0.0]})
    assert drive(MoveCartesianPose("go", {"skill": "far"}), ctx) == "failed"


@pytest.mark.parametrize("payload", [
    {"space": "joint", "goal": (Q_HOME + 0.1).tolist(), "profile": "trapezoidal",
     "v_max": 0.5, "a_max": 1.0},
    {"space": "joint", "goal": (Q_HOME - 0.1).tolist(), "profile": "minimum_jerk",
     "duration": 1.0},
    {"space": "cartesian", "goal": [0.75, 0.05, 0.45, 0.0, 1.0, 0.0, 0.0],
     "profile": "minimum_jerk", "duration": 1.0},
])
def test_ptp_move(tmp_path: Path, payload: dict) -> None:
    ctx = make_context(tmp_path)
    put(ctx, "move", "ptp", payload)
    assert drive(PtpMove("go", {"skill": "move"}), ctx) == "done"
    if payload["space"] == "joint":
        np.testing.assert_allclose(_q(ctx), payload["goal"], atol=1e-6)
    else:
        np.testing.assert_allclose(_pose(ctx)[:3], payload["goal"][:3], atol=1e-6)


def test_ptp_move_wrong_size_fails(tmp_path: Path) -> None:
    ctx = make_context(tmp_path)
    put(ctx, "move", "ptp", {"space": "joint", "goal": [0.1, 0.2], "duration": 1.0})
    assert drive(PtpMove("go", {"skill": "move"}), ctx) == "failed"


def _joint_demo(delta: np.ndarray, T: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    t = np.linspace(0.0, T, 201)
    return t, minimum_jerk(Q_HOME, Q_HOME + delta, T, t).y


def test_play_dmp_and_aldmp(tmp_path: Path) -> None:
    ctx = make_context(tmp_path)
    t, y = _joint_demo(np.array([0.2, 0.1, -0.1, 0.1, 0.0, 0.1, 0.2]))
    store = store_of(ctx)
    store.put(Skill.from_object("dmp_move", DMP.fit(t, y, 20)))
    store.put(Skill.from_object("al_move", ALDMP.fit(t, y, 20, 20)))
    assert drive(PlaySkill("a", {"skill": "dmp_move"}), ctx) == "done"
    np.testing.assert_allclose(_q(ctx), y[-1], atol=5e-3)
    put(ctx, "home", "joint_pose", {"q": Q_HOME.tolist()})
    assert drive(MoveJointPose("h", {"skill": "home"}), ctx) == "done"
    t0 = ctx.cell.clock.now()
    assert drive(PlaySkill("b", {"skill": "al_move", "speed": 2.0}), ctx) == "done"
    np.testing.assert_allclose(_q(ctx), y[-1], atol=5e-3)
    assert ctx.cell.clock.now() - t0 < 0.9     # twice as fast as the 1 s demonstration


def test_play_cartesian_dmp(tmp_path: Path) -> None:
    ctx = make_context(tmp_path)
    t = np.linspace(0.0, 1.0, 201)
    goal = np.array([0.7, 0.1, 0.4, 0.0, 1.0, 0.0, 0.0])
    poses = minimum_jerk_pose(POSE_HOME, goal, 1.0, t).pose
    store_of(ctx).put(Skill.from_object("cart", CartesianDMP.fit(t, poses, 20)))
    assert drive(PlaySkill("a", {"skill": "cart"}), ctx) == "done"
    np.testing.assert_allclose(_pose(ctx)[:3], goal[:3], atol=5e-3)


def test_play_family_at_query_and_out_of_region(tmp_path: Path) -> None:
    ctx = make_context(tmp_path)
    demos, queries = [], []
    for dx in (-0.1, 0.0, 0.1):
        for dy in (-0.1, 0.1):
            demos.append(_joint_demo(np.array([dx, dy, 0.0, 0.0, 0.0, 0.0, 0.1])))
            queries.append([dx, dy])
    fam = SkillFamily.fit(demos, np.array(queries), kind="dmp", n_weights=15)
    store_of(ctx).put(Skill.from_object("fam", fam))
    with pytest.raises(BadInput, match="query"):
        PlaySkill("p", {"skill": "fam"}).setup(ctx)
    assert drive(PlaySkill("p", {"skill": "fam", "query": [0.05, 0.0]}), ctx) == "done"
    np.testing.assert_allclose(_q(ctx)[:2], Q_HOME[:2] + [0.05, 0.0], atol=0.02)
    assert drive(PlaySkill("p", {"skill": "fam", "query": [5.0, 5.0]}), ctx) == "failed"
    assert "region" in journal_of(ctx).of("state_failed")[-1]["error"].lower()


def test_play_wrong_dimension_fails(tmp_path: Path) -> None:
    ctx = make_context(tmp_path)
    t = np.linspace(0.0, 1.0, 101)
    y = minimum_jerk(np.zeros(3), np.ones(3), 1.0, t).y
    store_of(ctx).put(Skill.from_object("three", DMP.fit(t, y, 10)))
    assert drive(PlaySkill("p", {"skill": "three"}), ctx) == "failed"
    assert "3 joints" in journal_of(ctx).of("state_failed")[0]["error"]
