"""SkillStore API: round trips of every kind, versions, history, trash, validation."""

from __future__ import annotations

import math
import subprocess
import sys
import tempfile
import unicodedata
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from engine.errors import Conflict, InvalidSkill, NotFound, SchemaError
from engine.provenance import Provenance
from engine.store import (
    KINDS,
    Skill,
    SkillStore,
    VersionedTable,
    check_name,
    get_doc,
    new_doc,
    remove_doc,
)
from engine.store.kinds import PRIMITIVE_KINDS, check_payload, payload_classes
from skills.aldmp import ALDMP
from skills.cartesian_dmp import CartesianDMP
from skills.dmp import DMP
from skills.family import SkillFamily

T = np.linspace(0.0, 1.0, 120)
S = 10 * T**3 - 15 * T**4 + 6 * T**5


def _joints(scale: float = 1.0) -> np.ndarray:
    return np.stack([scale * S, 0.5 * S + 0.1 * np.sin(np.pi * S), -0.3 * S], axis=1)


def _poses() -> np.ndarray:
    angle = 0.5 * S
    return np.column_stack([0.3 * S, 0.1 * S, 0.2 + 0.05 * S, np.cos(angle / 2),
                            np.zeros_like(S), np.zeros_like(S), np.sin(angle / 2)])


def _objects() -> dict[str, object]:
    fam = SkillFamily.fit([(T, _joints(1.0)), (T, _joints(1.5)), (T, _joints(2.0))],
                          [[0.0], [0.5], [1.0]], kind="dmp", n_weights=10)
    return {"dmp": DMP.fit(T, _joints(), 15), "aldmp": ALDMP.fit(T, _joints(), 15, 15),
            "cartesian_dmp": CartesianDMP.fit(T, _poses(), 15), "family": fam}


@pytest.fixture(scope="module")
def objects() -> dict[str, object]:
    return _objects()


@pytest.fixture
def store(tmp_path: Path) -> SkillStore:
    return SkillStore(tmp_path / "store")


def _jp(name: str, q: list[float] | None = None) -> Skill:
    return Skill(name, "joint_pose", {"q": q if q is not None else [0.0, 0.5, -1.0]})


def test_every_class_kind_round_trips_exactly(store: SkillStore,
                                              objects: dict[str, object]) -> None:
    for kind, obj in objects.items():
        stored = store.put(Skill.from_object(f"s_{kind}", obj))
        assert stored.kind == kind and stored.version == 1
        back = store.get(f"s_{kind}")
        assert back.payload == obj.to_dict()  # type: ignore[attr-defined]
        rebuilt = back.to_object()
        assert type(rebuilt) is type(obj)
        assert rebuilt.to_dict() == obj.to_dict()  # type: ignore[attr-defined]
    t1, y1 = store.get("s_dmp").to_object().rollout(0.01)
    t2, y2 = objects["dmp"].rollout(0.01)  # type: ignore[attr-defined]
    np.testing.assert_array_equal(y1, y2)


def test_pose_and_ptp_kinds(store: SkillStore) -> None:
    q = [0.1, -0.2, 0.3, -1.5, 0.0, 1.2, 0.7]
    store.put(_jp("home", q))
    np.testing.assert_array_equal(store.get("home").to_object(), q)
    pose = [0.4, 0.0, 0.3, 1.0, 0.0, 0.0, 0.0]
    store.put(Skill("above", "cartesian_pose", {"pose": pose}))
    assert store.get("above").payload == {"pose": pose}
    store.put(Skill("move", "ptp", {"space": "joint", "goal": q, "v_max": 1.0,
                                    "a_max": [2.0] * 7}))
    store.put(Skill("slide", "ptp", {"space": "cartesian", "goal": pose, "duration": 2.0,
                                     "profile": "minimum_jerk"}))
    assert store.names() == ["above", "home", "move", "slide"]
    assert set(KINDS) == {"joint_pose", "cartesian_pose", "ptp", "dmp", "cartesian_dmp",
                          "aldmp", "family", "reconfiguration"}


def test_floats_survive_bit_for_bit(store: SkillStore) -> None:
    rng = np.random.default_rng(7)
    q = (rng.standard_normal(50) * 10.0 ** rng.integers(-300, 5, 50)).tolist()
    q += [5e-324, 999_999.999_999_999_9, -0.0, 0.1 + 0.2]
    store.put(_jp("odd", q))
    back = store.get("odd").payload["q"]
    assert [x.hex() for x in back] == [x.hex() for x in q]


def test_positions_beyond_physical_range_are_refused(store: SkillStore) -> None:
    with pytest.raises(SchemaError, match=r"payload.q holds 1.797693e\+308; at most 1e\+06"):
        store.put(_jp("far", [0.0, 1.7976931348623157e308]))
    assert "far" not in store


def test_versions_and_conflict_message_names_writer(tmp_path: Path) -> None:
    store = SkillStore(tmp_path / "s", clock=lambda: "2026-12-14T10:00:00.000000Z")
    assert store.put(_jp("a")).version == 1
    with pytest.raises(Conflict) as exc:
        store.put(_jp("a"))
    assert "already exists" in str(exc.value) and "2026-12-14T10:00:00" in str(exc.value)
    assert store.put(_jp("a", [1.0]), expected_version=1).version == 2
    with pytest.raises(Conflict) as exc:
        store.put(_jp("a", [2.0]), expected_version=1)
    msg = str(exc.value)
    assert "version 2" in msg and "not 1" in msg and "@" in msg and "2026-12-14" in msg
    assert exc.value.current == 2 and exc.value.expected == 1
    assert exc.value.written_at == "2026-12-14T10:00:00.000000Z"
    with pytest.raises(Conflict, match="does not exist"):
        store.put(_jp("new"), expected_version=3)
    assert store.put(_jp("a", [3.0]), overwrite=True).version == 3
    assert store.get("a").payload == {"q": [3.0]}


def test_history_restore_and_old_versions(store: SkillStore) -> None:
    for i in range(4):
        store.put(_jp("a", [float(i)]), expected_version=i or None)
    assert [h.version for h in store.history("a")] == [1, 2, 3]
    assert store.get("a", 2).payload == {"q": [1.0]}
    restored = store.restore("a", 1)
    assert restored.version == 5 and restored.restored_from == 1
    assert store.get("a").payload == {"q": [0.0]}
    assert [h.version for h in store.history("a")] == [1, 2, 3, 4]
    with pytest.raises(NotFound, match="no version 9"):
        store.restore("a", 9)
    with pytest.raises(Conflict, match="already the current"):
        store.restore("a", 5)
    with pytest.raises(NotFound):
        store.history("never")


def test_trash_undelete_empty_and_version_continuation(store: SkillStore) -> None:
    store.put(_jp("a", [1.0]))
    store.put(_jp("a", [2.0]), expected_version=1)
    info = store.delete("a")
    assert info.version == 2 and info.deleted_by
    assert store.names() == []
    with pytest.raises(NotFound, match="trash"):
        store.get("a")
    assert [t.name for t in store.trash()] == ["a"]
    back = store.undelete("a")
    assert back.version == 2 and back.payload == {"q": [2.0]}
    assert store.trash() == []
    with pytest.raises(NotFound, match="not in the trash"):
        store.undelete("a")
    store.delete("a")
    # Re-creating a deleted name continues its version numbers: (name, version) is unique.
    assert store.put(_jp("a", [3.0])).version == 3
    with pytest.raises(Conflict, match="current version 3 exists"):
        store.undelete("a")
    assert store.get("a", 2).payload == {"q": [2.0]}   # still in the trash
    store.put(_jp("b")); store.delete("b")  # noqa: E702
    assert store.empty_trash() == 2
    assert store.trash() == []
    with pytest.raises(NotFound):
        store.get("b")
    assert store.get("a").payload == {"q": [3.0]}
    assert [h.version for h in store.history("a")] == [1]
    blobs = list((store.path / "skills.blobs").glob("*.json"))
    assert len(blobs) == 2   # [1.0] and [3.0]; [2.0] and b's payload were collected


def test_provenance_recorded_and_kept(store: SkillStore) -> None:
    prov = Provenance.now("teach", robot="franka_panda",
                          cell_state={"tool": "gripper", "rail_position": 0.35,
                                      "table_index": 2, "hexapods": {"h1": [0.1] * 6}})
    store.put(Skill("a", "joint_pose", {"q": [0.0]}, prov, "approach the peg"))
    got = store.get("a")
    assert got.provenance == prov and got.description == "approach the peg"
    assert got.provenance is not None and got.provenance.time.endswith("Z")
    default = store.put(_jp("b")).provenance
    assert default is not None and default.source == "teach" and default.author
    with pytest.raises(SchemaError, match="source"):
        Provenance.now("stolen")  # type: ignore[arg-type]


@pytest.mark.parametrize("name", ["", "a/b", "a\\b", "tab\there", "nl\n", "nul\x00", "..",
                                  " lead", "trail ", "x" * 129, "bidi\u202e", 5, "*", "-dash",
                                  ".hidden", "a*b", "what?", "pick:1", "q'uote"])
def test_bad_names_rejected_and_nothing_written(store: SkillStore, name: object) -> None:
    with pytest.raises(InvalidSkill):
        store.put(Skill(name, "joint_pose", {"q": [0.0]}))  # type: ignore[arg-type]
    assert not list(store.path.rglob("*.json"))


def test_good_names_accepted() -> None:
    for name in ["pick_peg", "Pick peg 2", "approach.v2", "déplacer", "x" * 128, "a-b_c",
                 "_draft", "2nd_pick", "抓取", "v1.2-rc"]:
        assert check_name(name) == name


def test_nfc_and_nfd_forms_of_a_name_are_one_skill(store: SkillStore) -> None:
    nfc, nfd = (unicodedata.normalize(form, "café") for form in ("NFC", "NFD"))
    assert nfc != nfd
    store.put(_jp(nfd))
    assert store.names() == [nfc] and nfd in store
    assert store.get(nfd).name == store.get(nfc).name == nfc
    with pytest.raises(Conflict, match="already exists"):
        store.put(_jp(nfc))
    store.rename(nfd, "plain")
    assert store.names() == ["plain"]


#: A valid two-joint DMP payload (what DMP.to_dict() gives), for the rows that spoil one key.
_DMP_PAYLOAD = {"weights": [[0.0, 0.0]], "start": [0.0, 0.0], "goal": [1.0, 0.5],
                "duration": 1.0, "alpha_z": 25.0, "beta_z": 6.25, "alpha_x": 4.0,
                "scaling": "amplitude"}


@pytest.mark.parametrize(("kind", "payload", "match"), [
    ("teleport", {"q": [0.0]}, "unknown skill kind"),
    ("joint_pose", {"q": [math.nan]}, "nan"),
    ("joint_pose", {"q": [0.0, math.inf]}, "inf"),
    ("joint_pose", {"q": []}, "non-empty"),
    ("joint_pose", {"pose": [0.0]}, "unknown key 'pose'"),
    ("joint_pose", {}, "lacks 'q'"),
    ("dmp", {**_DMP_PAYLOAD, "surprise": 1}, "unknown key 'surprise'"),
    ("dmp", {**_DMP_PAYLOAD, "duration": 1e308}, "at most 3600 s"),
    ("dmp", {**_DMP_PAYLOAD, "goal": [1e300, 0.0]}, r"at most 1e\+06"),
    ("joint_pose", {"q": np.zeros(3)}, "numpy"),
    ("joint_pose", {"q": [True]}, "numbers"),
    ("joint_pose", [0.0], "object"),
    ("cartesian_pose", {"pose": [0, 0, 0, 2.0, 0, 0, 0]}, "unit quaternion"),
    ("cartesian_pose", {"pose": [0, 0, 0, 1.0]}, "7 numbers"),
    ("ptp", {"space": "joint", "goal": [0.0], "v_max": 1.0}, "a_max"),
    ("ptp", {"space": "joint", "goal": [0.0], "v_max": -1.0, "a_max": 1.0}, "> 0"),
    ("ptp", {"space": "orbit", "goal": [0.0], "duration": 1.0}, "space"),
    ("ptp", {"space": "cartesian", "goal": [0, 0, 0, 1.0, 0, 0, 0], "v_max": 1.0,
             "a_max": 1.0}, "minimum_jerk"),
    ("dmp", {"weights": [[0.0, 1.0], [1.0]], "start": [0.0], "goal": [1.0]}, "rectangular"),
    ("joint_pose", {"q": [0.0], "kind": "dmp"}, "but the skill is"),
])
def test_bad_payloads_rejected_and_nothing_lost(store: SkillStore, kind: str,
                                                payload: object, match: str) -> None:
    store.put(_jp("keep"))
    before = {p.name: p.read_bytes() for p in store.path.rglob("*") if p.is_file()}
    with pytest.raises(InvalidSkill, match=match):
        store.put(Skill("keep", kind, payload), expected_version=1)  # type: ignore[arg-type]
    after = {p.name: p.read_bytes() for p in store.path.rglob("*") if p.is_file()}
    assert after == before
    assert store.get("keep").version == 1


def test_class_rejects_inconsistent_payload(store: SkillStore,
                                            objects: dict[str, object]) -> None:
    payload = objects["dmp"].to_dict()  # type: ignore[attr-defined]
    payload["start"] = payload["start"][:2]
    with pytest.raises(SchemaError, match="start"):
        store.put(Skill("d", "dmp", payload))
    payload = objects["aldmp"].to_dict()  # type: ignore[attr-defined]
    payload["length"] = -1.0
    with pytest.raises(SchemaError, match="length"):
        check_payload("aldmp", payload)


def _malformed(kind: str, payload: dict[str, object]) -> tuple[dict[str, object], str]:
    """A malformed copy of a good ``payload`` of ``kind`` and what the refusal names. For aldmp
    and family it passes the structural check: only their class refuses it."""
    bad = dict(payload)
    if kind == "dmp":
        bad["scaling"] = "log"
        return bad, "scaling"
    if kind == "cartesian_dmp":
        bad["weights"] = [row[:5] for row in payload["weights"]]  # type: ignore[attr-defined]
        return bad, "6 columns"
    if kind == "aldmp":
        del bad["duration"]  # optional structurally; ALDMP.from_dict needs it
        return bad, "not accepted by ALDMP.*duration"
    bad["method"] = "cubic"  # family: only SkillFamily knows its methods
    return bad, "not accepted by SkillFamily.*method"


@pytest.mark.parametrize("kind", PRIMITIVE_KINDS)
def test_a_malformed_payload_of_every_primitive_kind_is_refused(
        store: SkillStore, objects: dict[str, object], kind: str) -> None:
    assert payload_classes()[kind] is type(objects[kind])
    bad, match = _malformed(kind, objects[kind].to_dict())  # type: ignore[attr-defined]
    with pytest.raises(SchemaError, match=match):
        check_payload(kind, bad)
    with pytest.raises(SchemaError, match=match):
        store.put(Skill(f"bad_{kind}", kind, bad))  # type: ignore[arg-type]
    assert f"bad_{kind}" not in store.names()


def test_every_primitive_kind_has_its_class() -> None:
    assert set(payload_classes()) == set(PRIMITIVE_KINDS)
    assert set(PRIMITIVE_KINDS) == set(KINDS) - {"joint_pose", "cartesian_pose", "ptp",
                                                        "reconfiguration"}


def test_storing_poses_does_not_load_the_motion_primitives(tmp_path: Path) -> None:
    """Regression: importing the classes with engine.store doubled the start-up of every
    store-only process (scipy comes with them); they are loaded on first use instead."""
    code = ("import sys; from engine.store import Skill, SkillStore; "
            f"SkillStore({str(tmp_path / 'store')!r}).put(Skill('home', 'joint_pose', "
            "{'q': [0.0, 1.0]})); print(sorted(m for m in ('scipy', 'skills') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]"


def test_huge_payload_rejected(tmp_path: Path) -> None:
    store = SkillStore(tmp_path / "s", max_payload_bytes=10_000)
    store.put(_jp("small", [0.5] * 100))
    with pytest.raises(InvalidSkill, match="MiB"):
        store.put(_jp("big", [0.123456789] * 2000))
    assert store.names() == ["small"]
    default = SkillStore(tmp_path / "d")
    with pytest.raises(InvalidSkill, match="limit of 32 MiB"):
        default.put(_jp("huge", [1.2345678901234567] * 1_800_000))
    assert default.names() == []


def test_put_many_is_all_or_nothing(store: SkillStore) -> None:
    store.put(_jp("b"))
    with pytest.raises(Conflict):
        store.put_many([_jp("a"), _jp("b"), _jp("c")])
    assert store.names() == ["b"]
    with pytest.raises(InvalidSkill, match="more than once"):
        store.put_many([_jp("x"), _jp("x")])
    stored = store.put_many([_jp("a"), _jp("b", [9.0]), _jp("c")], overwrite=True)
    assert [s.version for s in stored] == [1, 2, 1]


def test_demonstration_kept_with_version(store: SkillStore) -> None:
    demo = {"columns": ["q1"], "t": [0.0, 1.0], "y": [[0.0], [1.0]]}
    store.put(_jp("a"), demonstration=demo)
    assert store.demonstration("a") == demo
    assert store.info("a").has_demonstration
    store.put(_jp("a", [1.0]), expected_version=1)
    assert store.demonstration("a") is None


def test_two_store_objects_see_each_others_writes(tmp_path: Path) -> None:
    one, two = SkillStore(tmp_path / "s"), SkillStore(tmp_path / "s")
    one.put(_jp("a", [1.0]))
    assert two.get("a").payload == {"q": [1.0]}   # two has now cached the file
    for i in range(2, 30):  # same size, same second: the write id still tells them apart
        one.put(_jp("a", [float(i)]), expected_version=i - 1)
        assert two.get("a").payload == {"q": [float(i)]}
        assert two.get("a").version == i


def test_generic_versioned_table_for_frames(store: SkillStore) -> None:
    frames = VersionedTable(store.db, "frames", lambda: ("op@cell", "2026-01-01T00:00:00Z"),
                            noun="frame")
    rec = frames.put("hexapod_1", {"pose": [0.1, 0, 0, 1, 0, 0, 0], "parent": "table"})
    assert rec.version == 1
    frames.put("hexapod_1", {"pose": [0.2, 0, 0, 1, 0, 0, 0], "parent": "table"},
               expected_version=1)
    assert frames.get("hexapod_1").body["pose"][0] == 0.2
    assert [r.version for r in frames.history("hexapod_1")] == [1]
    assert frames.keys() == ["hexapod_1"] and store.names() == []
    with pytest.raises(Conflict, match="frame 'hexapod_1'"):
        frames.put("hexapod_1", {"pose": []})


def test_rename_moves_old_name_to_trash(store: SkillStore) -> None:
    store.put(_jp("old", [1.0]))
    store.put(_jp("taken"))
    with pytest.raises(Conflict, match="already exists"):
        store.rename("old", "taken")
    with pytest.raises(InvalidSkill):
        store.rename("old", "bad/name")
    with pytest.raises(NotFound):
        store.rename("ghost", "new")
    new = store.rename("old", "new")
    assert new.version == 1 and new.payload == {"q": [1.0]}
    assert store.names() == ["new", "taken"]
    assert [t.name for t in store.trash()] == ["old"]
    store.undelete("old")
    assert store.get("old").payload == {"q": [1.0]}


@settings(max_examples=50, deadline=None)
@given(name=st.text(min_size=0, max_size=140),
       q=st.lists(st.floats(-1e6, 1e6), min_size=1, max_size=20))
def test_any_name_is_either_rejected_or_round_trips(name: str, q: list[float]) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        store = SkillStore(Path(tmp) / "s")
        try:
            check_name(name)
        except InvalidSkill:
            with pytest.raises(InvalidSkill):
                store.put(_jp(name, q))
            assert store.names() == []
            return
        store.put(_jp(name, q))
        assert store.names() == [unicodedata.normalize("NFC", name)]
        got = store.get(name).payload["q"]
        assert [x.hex() for x in got] == [float(x).hex() for x in q]


def test_generic_keyed_and_journal_tables(store: SkillStore) -> None:
    with store.db.transaction() as tx:
        jobs = tx.table("jobs", "jobs")
        jobs.insert(new_doc({"state": "queued"}, "job-42"))
        tx.table("journal/run-1", "events", keyed=False).insert({"t": 0.5, "event": "start"})
    with store.db.transaction() as tx:
        jobs = tx.table("jobs", "jobs")
        assert get_doc(jobs, "job-42") == {"state": "queued"}
        remove_doc(jobs, "job-42")
        jobs.insert(new_doc({"state": "done"}, "job-42"))
        tx.table("journal/run-1", "events", keyed=False).insert({"t": 1.5, "event": "stop"})
    with store.db.snapshot() as tx:
        assert tx.keys("jobs", "jobs") == ["job-42"]
        assert get_doc(tx.table("jobs", "jobs"), "job-42") == {"state": "done"}
        events = tx.table("journal/run-1", "events", keyed=False)
        assert [e["event"] for e in events] == ["start", "stop"]
    with pytest.raises(ValueError, match="bad table file name"):
        store.db.file_path("../escape")
