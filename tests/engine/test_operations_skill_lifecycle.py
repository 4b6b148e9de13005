"""The skill lifecycle (engine.operations.skill_lifecycle) on a real store and real behaviour
files: one where-used rule for delete and rename, force, undelete, restore, empty trash."""

from __future__ import annotations

from pathlib import Path

import pytest

from engine.errors import Conflict, NotFound
from engine.operations.skill_lifecycle import SkillLifecycle
from engine.store import Skill, SkillStore
from engine.where_used import SkillInUse


@pytest.fixture
def life(tmp_path: Path) -> SkillLifecycle:
    store = SkillStore(tmp_path / "store")
    store.put(Skill("home", "joint_pose", {"q": [0.0] * 7}))
    store.put(Skill("home", "joint_pose", {"q": [0.1] * 7}), expected_version=1)
    store.put(Skill("free", "joint_pose", {"q": [0.2] * 7}))
    beh = tmp_path / "behaviours"
    (beh / "sub").mkdir(parents=True)
    for i in range(5):
        (beh / f"b{i}.yaml").write_text(f"states:\n  - skill: home\n    next: s{i}\n")
    (beh / "sub" / "twice.yaml").write_text("a: home\nb: [home]\n")
    return SkillLifecycle(store, beh)


def test_delete_of_a_used_skill_is_refused_naming_references_unless_forced(
        life: SkillLifecycle) -> None:
    with pytest.raises(SkillInUse) as err:
        life.delete("home")
    refusal = err.value
    assert isinstance(refusal, Conflict) and refusal.kind == "conflict"
    assert refusal.action == "delete" and len(refusal.where_used.references) == 7
    assert refusal.uses == ("skill 'home' is used by 7 behaviour references: b0.yaml:2, "
                            "b1.yaml:2, b2.yaml:2 and 4 more")
    assert str(refusal) == refusal.uses + "; pass --force to move it to the trash anyway"
    assert "\n" not in str(refusal)
    assert life.store.names() == ["free", "home"]                  # nothing happened
    with pytest.raises(SkillInUse):
        life.check_delete("home")
    done = life.delete("home", force=True)
    assert done.info.version == 2 and done.info.deleted_by
    assert done.where_used.used
    assert [t.name for t in life.store.trash()] == ["home"]
    assert life.undelete("home").version == 2


def test_rename_follows_the_same_rule(life: SkillLifecycle) -> None:
    with pytest.raises(SkillInUse, match="7 behaviour references.*pass --force to rename it "
                                         "anyway"):
        life.rename("home", "park")
    renamed = life.rename("home", "park", force=True)
    assert renamed.skill.name == "park" and renamed.old == "home"
    assert life.store.names() == ["free", "park"]
    assert not life.where_used("park").used
    assert life.rename("park", "park2").skill.name == "park2"       # not used: no force


def test_free_skills_go_and_come_back(life: SkillLifecycle) -> None:
    assert life.check_delete("free").references == []
    assert not life.delete("free").where_used.used
    with pytest.raises(NotFound, match="in the trash"):
        life.check_delete("free")
    with pytest.raises(NotFound, match="no skill named 'nothing'"):
        life.delete("nothing")
    assert life.undelete("free").version == 1
    assert life.restore("home", 1).payload["q"] == [0.0] * 7
    assert life.store.info("home").restored_from == 1
    life.delete("free")
    assert life.empty_trash() == 1
    with pytest.raises(NotFound):
        life.undelete("free")


def test_a_stale_version_is_a_conflict(life: SkillLifecycle) -> None:
    with pytest.raises(Conflict, match="version 2, not 1"):
        life.delete("home", force=True, expected_version=1)
    with pytest.raises(Conflict):
        life.rename("free", "home")                                 # the new name exists


def test_usage_scans_once_for_every_name(life: SkillLifecycle, tmp_path: Path) -> None:
    (life.behaviours / "broken.yaml").write_text("a: [unclosed\n")
    usage = life.usage(["home", "free", "ghost"])
    assert set(usage) == {"home", "free", "ghost"}
    assert len(usage["home"].references) == 7 and not usage["free"].used
    assert [p.name for p, _ in usage["home"].unreadable] == ["broken.yaml"]
    assert usage["home"].describe(limit=10).endswith("sub/twice.yaml:2")
    assert SkillLifecycle(life.store, tmp_path / "none").usage(["home"])["home"].references == []
