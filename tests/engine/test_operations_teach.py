"""The teaching pipeline (engine.operations.teach) on a real store: every kind, every check
before the overwrite question, the standstill option, commit and lost races."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from engine.demonstration import POSE_COLUMNS, Capture, Demonstration, check_recording
from engine.errors import BadInput, Conflict, InvalidSkill
from engine.operations import teach
from engine.provenance import Provenance
from engine.store import Skill, SkillStore
from skills import ALDMP, DMP, CartesianDMP
from skills.pauses import remove_standstills


def _s(u: np.ndarray) -> np.ndarray:
    return 10 * u**3 - 15 * u**4 + 6 * u**5


def _joints(scale: float = 1.0, n: int = 150) -> Demonstration:
    t = np.linspace(0.0, 1.5, n)
    s = _s(t / 1.5)
    y = np.stack([scale * 0.6 * s, 0.3 * s + 0.05 * np.sin(np.pi * s), -0.4 * scale * s],
                 axis=1)
    return Demonstration.of_joints(t, y, "demo.csv")


def _paused() -> Demonstration:
    """Two presses with the arm at rest between them (0.6 s to 1.0 s)."""
    t = np.arange(0.0, 2.0, 0.01)
    s = 0.5 * _s(np.clip(t / 0.6, 0, 1)) + 0.5 * _s(np.clip((t - 1.0) / 0.6, 0, 1))
    return Demonstration.of_joints(t, np.stack([s, 0.5 * s, np.sin(s)], axis=1), "paused.csv")


def _poses() -> Demonstration:
    d = _joints()
    a = 0.4 * d.y[:, 0]
    poses = np.column_stack([d.y, np.cos(a / 2), np.zeros_like(a), np.sin(a / 2),
                             np.zeros_like(a)])
    return Demonstration.of_poses(d.t, poses, "pose.csv")


def _capture(kind: str, demo: Demonstration | None = None, goal: float = 0.0) -> Capture:
    q = np.array([0.1, -0.2, 0.0, -2.0, 0.0, 1.6, 0.7])
    pose = np.array([0.5 + goal, 0.1, 0.4, 0.0, 1.0, 0.0, 0.0])
    if kind == "mark" or demo is None:
        return Capture(1, "mark", "2026-01-02T03:04:05Z", 1.0, "gripper", q, pose,
                       {"tool": "gripper"}, "keyboard", "op")
    poses = np.tile(pose, (demo.t.size, 1))
    poses[:, 0] += 0.1 * demo.y[:, 0]                            # the flange follows q1
    return Capture(2, "recording", "2026-01-02T03:04:05Z", 1.0, "gripper", demo.y[-1], pose,
                   {"tool": "gripper"}, "keyboard", "op", demo.t, demo.y, poses)


@pytest.fixture
def store(tmp_path: Path) -> SkillStore:
    return SkillStore(tmp_path / "store")


PROV = Provenance("op", "cell", "2026-01-02T03:04:05Z", "teach")


def test_every_demonstration_kind_fits_like_the_library(store: SkillStore) -> None:
    d = _joints()
    raw = teach.FitOptions(pauses="refuse")
    expected = {"aldmp": ALDMP.fit(d.t, d.y).to_dict(), "dmp": DMP.fit(d.t, d.y).to_dict()}
    for kind, payload in expected.items():
        prepared = teach.prepare_demonstration(store, kind, kind, d, provenance=PROV,
                                               options=raw)
        assert prepared.skill.payload == payload and prepared.existing is None
        assert prepared.demonstration is d and prepared.standstill_seconds == 0.0
    # the default of both front ends cuts standstills out (the library's removal): a regular
    # demonstration has none, so it is fitted as it is
    default = teach.prepare_demonstration(store, "a", "aldmp", d, provenance=PROV)
    assert default.skill.payload == expected["aldmp"] and default.standstill_seconds == 0.0
    p = _poses()
    cart = teach.prepare_demonstration(store, "c", "cartesian_dmp", p, provenance=PROV,
                                       options=raw)
    assert cart.skill.payload == CartesianDMP.fit(p.t, p.y).to_dict()
    cut = teach.prepare_demonstration(store, "c", "cartesian_dmp", p, provenance=PROV)
    assert cut.skill.payload == CartesianDMP.fit(p.t, p.y, pauses="remove").to_dict()
    ptp = teach.prepare_demonstration(store, "p", "ptp", p, provenance=PROV).skill.payload
    assert ptp["space"] == "cartesian" and ptp["profile"] == "minimum_jerk"
    assert ptp["duration"] == pytest.approx(1.5)
    trap = teach.prepare_demonstration(store, "j", "ptp", d, provenance=PROV,
                                       options=teach.FitOptions(v_max=1.0, a_max=2.0))
    assert trap.skill.payload["profile"] == "trapezoidal"
    assert store.names() == []                                   # prepare writes nothing


def test_every_check_fails_before_anything_is_written(store: SkillStore) -> None:
    d = _joints()
    with pytest.raises(InvalidSkill, match="path separator"):
        teach.prepare_demonstration(store, "a/b", "aldmp", d, provenance=PROV)
    with pytest.raises(BadInput, match="pose.csv holds poses.*cartesian_dmp or ptp"):
        teach.prepare_demonstration(store, "x", "aldmp", _poses(), provenance=PROV)
    with pytest.raises(BadInput, match="demo.csv holds joints"):
        teach.prepare_demonstration(store, "x", "cartesian_dmp", d, provenance=PROV)
    with pytest.raises(BadInput, match="v_max and a_max"):
        teach.prepare_demonstration(store, "x", "ptp", d, provenance=PROV,
                                    options=teach.FitOptions(v_max=1.0))
    with pytest.raises(BadInput, match="too short to save as dmp: 20 samples.*record at least "
                       "50 samples"):
        teach.prepare_demonstration(store, "x", "dmp", _joints(n=20), provenance=PROV,
                                    options=teach.FitOptions(n_weights=50))
    with pytest.raises(BadInput, match="fitted as one of"):
        teach.prepare_demonstration(store, "x", "family", d, provenance=PROV)
    with pytest.raises(InvalidSkill, match="description"):
        teach.prepare_demonstration(store, "x", "dmp", d, provenance=PROV,
                                    description="x" * 5000)
    assert store.names() == [] and store.trash() == []


def test_refuse_names_the_pause_and_the_option_split_the_segments(store: SkillStore) -> None:
    d = _paused()
    with pytest.raises(BadInput) as err:
        teach.prepare_demonstration(store, "x", "aldmp", d, provenance=PROV,
                                    options=teach.FitOptions(pauses="refuse"))
    text = str(err.value)
    assert text.startswith("paused.csv stops at t = 0.58 s to 1.02 s; ")
    assert "--pauses remove" in text and "3.3.1" in text and "\n" not in text
    with pytest.raises(BadInput, match=r"paused.csv stops at t = 0.58 s to 1.02 s and splits "
                       r"into the regular segments 0-0.58 s, 1.02-1.99 s; .*--pauses remove"):
        teach.prepare_demonstration(store, "x", "aldmp", d, provenance=PROV,
                                    options=teach.FitOptions(pauses="split"))
    prepared = teach.prepare_demonstration(store, "x", "aldmp", d, provenance=PROV)
    t2, y2, removed = remove_standstills(d.t, d.y)
    assert prepared.standstill_seconds == pytest.approx(removed) and removed > 0.4
    assert prepared.skill.payload == ALDMP.fit(t2, y2).to_dict()
    assert prepared.demonstration is not None
    np.testing.assert_array_equal(prepared.demonstration.t, t2)


def test_a_reversal_is_refused_even_with_standstills_removed(store: SkillStore) -> None:
    t = np.linspace(0.0, 2.0, 201)
    y = np.sin(0.5 * np.pi * t)[:, None]                       # there and back
    d = Demonstration.of_joints(t, y, "back.csv")
    with pytest.raises(BadInput, match="back.csv reverses or stops at t = 0.99 s.* even.*a dmp"):
        teach.prepare_demonstration(store, "x", "aldmp", d, provenance=PROV,
                                    options=teach.FitOptions(pauses="remove"))


def test_commit_stores_once_and_an_existing_name_needs_its_version(store: SkillStore) -> None:
    d = _joints()
    first = teach.prepare_demonstration(store, "a", "dmp", d, provenance=PROV,
                                        options=teach.FitOptions(pauses="refuse"))
    stored = teach.commit(store, first, None)
    assert stored.version == 1 and store.demonstration("a") == d.to_dict()
    again = teach.prepare_demonstration(store, "a", "aldmp", d, provenance=PROV)
    assert again.existing is not None and again.existing.version == 1
    assert again.existing.kind == "dmp" and again.existing.written_by == stored.written_by
    with pytest.raises(Conflict, match="already exists.*--overwrite"):
        teach.commit(store, again, None)
    assert teach.commit(store, again, again.existing.version).version == 2
    assert [h.version for h in store.history("a")] == [1]


def test_a_lost_race_is_a_conflict_and_refresh_shows_the_winner(store: SkillStore) -> None:
    prepared = teach.prepare_demonstration(store, "a", "dmp", _joints(), provenance=PROV)
    assert prepared.existing is None
    store.put(Skill("a", "joint_pose", {"q": [0.0] * 3}))         # another console was faster
    with pytest.raises(Conflict):
        teach.commit(store, prepared, None)
    fresh = teach.refresh(store, prepared)
    assert fresh.existing is not None and fresh.existing.kind == "joint_pose"
    assert teach.commit(store, fresh, fresh.existing.version).kind == "dmp"


def test_captures_become_every_kind_the_console_offers(store: SkillStore) -> None:
    mark = _capture("mark")
    assert teach.kinds_for(mark) == teach.MARK_KINDS
    joint = teach.prepare_capture(store, "m", "joint_pose", mark, robot="panda")
    assert joint.skill.payload == {"q": mark.q.tolist()} and joint.demonstration is None
    prov = joint.skill.provenance
    assert prov is not None and prov.robot == "panda" and prov.source == "teach"
    assert prov.cell_state["captured_at"] == mark.taken_at
    assert prov.cell_state["capture_source"] == "keyboard" and prov.cell_state["tool"]
    pose = teach.prepare_capture(store, "p", "cartesian_pose", mark).skill.payload["pose"]
    assert np.isclose(np.linalg.norm(pose[3:]), 1.0)
    with pytest.raises(BadInput, match="a mark can be saved as .*not 'aldmp'"):
        teach.prepare_capture(store, "x", "aldmp", mark)
    rec = _capture("recording", _paused())
    assert teach.kinds_for(rec) == teach.RECORDING_KINDS
    for kind in ("aldmp", "dmp", "cartesian_dmp", "ptp"):
        prepared = teach.prepare_capture(store, kind, kind, rec)
        assert prepared.skill.kind == kind and prepared.standstill_seconds > 0.3
        assert prepared.demonstration is not None
        assert prepared.demonstration.space == ("cartesian" if kind == "cartesian_dmp"
                                                else "joint")
    cart = teach.prepare_capture(store, "c", "cartesian_dmp", rec).demonstration
    assert cart is not None and cart.columns == POSE_COLUMNS
    with pytest.raises(BadInput, match="at least 2 recordings"):
        teach.prepare_capture(store, "f", "family", rec, members=[rec])
    others = [_capture("recording", _joints(s), goal=0.1 * s) for s in (0.8, 1.2)]
    fam = teach.prepare_capture(store, "f", "family", rec, members=others)
    assert fam.skill.kind == "family" and fam.demonstration is None
    assert np.asarray(fam.skill.payload["queries"]).shape == (3, 3)
    assert store.names() == []


def test_a_recording_that_does_not_move_or_is_too_short_is_refused(store: SkillStore) -> None:
    t = np.linspace(0.0, 2.0, 41)
    still = Demonstration.of_joints(t, np.tile([0.1, 0.2, 0.3], (41, 1)))
    rec = _capture("recording", still)
    with pytest.raises(BadInput, match="capture 2 does not move \\(2.00 s recorded"):
        teach.prepare_capture(store, "x", "aldmp", rec)
    short = _capture("recording", Demonstration.of_joints(t[:5], _joints().y[:5]))
    with pytest.raises(BadInput, match="too short \\(5 samples, 0.20 s\\)"):
        teach.prepare_capture(store, "x", "dmp", short)
    with pytest.raises(BadInput, match="too short"):
        check_recording([])


def test_learn_and_generalize_go_through_the_same_checks(store: SkillStore) -> None:
    demos = [_joints(s) for s in (0.8, 1.0, 1.2, 1.4)]
    queries = np.array([[-0.8], [-0.4], [0.0], [0.4]])
    with pytest.raises(BadInput, match="3 query rows for 4 demonstrations"):
        teach.prepare_family(store, "reach", demos, queries[:3], provenance=PROV)
    with pytest.raises(BadInput, match="holds poses"):
        teach.prepare_family(store, "reach", [*demos[:3], _poses()], queries, provenance=PROV)
    fam = teach.prepare_family(store, "reach", demos, queries, provenance=PROV)
    teach.commit(store, fam, None)
    with pytest.raises(BadInput, match="paused.csv stops.*--pauses remove"):
        teach.prepare_family(store, "x", [*demos[:3], _paused()], queries, provenance=PROV,
                             options=teach.FitOptions(pauses="refuse"))
    cut = teach.prepare_family(store, "x", [*demos[:3], _paused()], queries, provenance=PROV)
    assert cut.standstill_seconds > 0.4
    gen = teach.prepare_generalized(store, "reach_mid", "reach", [-0.2])
    assert gen.skill.kind == "aldmp" and gen.existing is None
    prov = gen.skill.provenance
    assert prov is not None and prov.source == "learned"
    assert prov.origin == {"family": "reach", "version": 1, "query": [-0.2]}
    teach.commit(store, gen, None)
    with pytest.raises(BadInput, match="reach_mid is a aldmp, not a family"):
        teach.prepare_generalized(store, "x", "reach_mid", [0.0])


def test_demonstration_round_trips_as_stored(store: SkillStore) -> None:
    d = _poses()
    back = Demonstration.from_dict(d.to_dict())
    np.testing.assert_array_equal(back.t, d.t)
    np.testing.assert_array_equal(back.y, d.y)
    assert back.space == "cartesian" and back.columns == POSE_COLUMNS
    legacy = {"columns": ["q1", "q2"], "t": [0.0, 1.0], "y": [[0, 0], [1, 1]]}
    assert Demonstration.from_dict(legacy).space == "joint"


def test_dmp_payload_may_carry_a_start_velocity(store: SkillStore) -> None:
    """The store's ``dmp`` kind takes the optional ``start_velocity`` of an AL-DMP converted
    for control (3.3.4); payloads without it still load."""
    from engine.errors import SchemaError
    from engine.store import check_payload

    d = _joints()
    al = ALDMP.fit(d.t, d.y)
    payload = al.to_dmp(0.01).to_dict()
    assert len(payload["start_velocity"]) == 3
    check_payload("dmp", payload)
    store.put(Skill("ctrl", "dmp", payload))
    assert store.get("ctrl").to_object().start_velocity_.tolist() == payload["start_velocity"]
    old = {k: v for k, v in payload.items() if k != "start_velocity"}
    check_payload("dmp", old)
    assert DMP.from_dict(old).start_velocity_.tolist() == [0.0, 0.0, 0.0]
    with pytest.raises(SchemaError, match="start_velocity must have 3 numbers"):
        check_payload("dmp", {**payload, "start_velocity": [0.0]})


def test_a_fit_that_does_not_reproduce_its_demonstration_is_refused() -> None:
    """Whatever the numerics of a fit did, a primitive whose roll-out ends elsewhere is never
    stored: the check rolls the fitted primitive out against its demonstration."""
    from engine.operations.teach import _check_reproduction

    t = np.linspace(0.0, 1.0, 101)
    y = np.outer(t, [0.3, -0.2])
    other = DMP.fit(t, np.outer(t, [0.3, 0.4]), 10)          # goes somewhere else
    demo = Demonstration.of_joints(t, y, source="demo.csv")
    with pytest.raises(BadInput, match="does not reproduce the demonstration .it ends"):
        _check_reproduction(demo, "dmp", other)
    _check_reproduction(demo, "dmp", DMP.fit(t, y, 10))        # its own fit passes
