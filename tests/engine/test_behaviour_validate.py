"""``cell check``: one test per validation error (file:line and the fix), against the real
fake cell and a real store."""

from __future__ import annotations

import re
import time
from pathlib import Path

import pytest
from _behaviour_states import registry, tree, write

from engine.behaviours.format import load_tree
from engine.behaviours.journal import StoreSkills
from engine.behaviours.schema import BehaviourError
from engine.behaviours.validate import check, default_registry
from engine.fake import default_fake_cell
from engine.store import Skill, SkillStore

HEAD = "parameters:\n  speed: {type: number, default: 1}\n  who: {type: text, default: home}\n" \
       "userdata:\n  n: 0\noutcomes: [finished, failed]\nstates:\n"


@pytest.fixture
def store(tmp_path: Path) -> SkillStore:
    s = SkillStore(tmp_path / "store")
    s.put(Skill(name="home", kind="joint_pose", payload={"q": [0.0] * 7}))
    s.put(Skill(name="spot", kind="cartesian_pose", payload={"pose": [0, 0, 0, 1, 0, 0, 0]}))
    return s


def _problems(tmp_path: Path, store: SkillStore, states: str, **subs: str) -> list[str]:
    b = tree(tmp_path / "behaviours", "b", HEAD + states, **subs)
    return [str(p) for p in check(b, registry=registry(), skills=StoreSkills(store),
                                  cell=default_fake_cell())]


def _one(problems: list[str], line: int, *words: str) -> None:
    hits = [p for p in problems if re.search(rf"b\.yaml:{line}: ", p) and "; fix: " in p
            and all(w in p for w in words)]
    assert hits, problems


OK = "  a: {type: step, transitions: {done: finished, failed: failed}}\n"

CASES: dict[str, tuple[str, int, tuple[str, ...]]] = {
    "unknown_type": ("  a: {type: stepp, transitions: {done: finished}}\n", 8,
                     ("unknown type 'stepp'", "did you mean 'step'")),
    "unknown_arg": ("  a: {type: step, args: {tick: 1}, transitions: {done: finished, failed: "
                    "failed}}\n", 8, ("no argument 'tick'", "did you mean 'ticks'")),
    "missing_arg": ("  a: {type: poll, transitions: {again: a, done: finished, failed: "
                    "failed}}\n", 8, ("needs argument 'times'", "add 'args")),
    "wrong_literal_type": ("  a: {type: step, args: {ticks: many}, transitions: {done: "
                           "finished, failed: failed}}\n", 8, ("expected a whole number",)),
    "enum_value": ("  a: {type: choose, args: {pick: maybe}, transitions: {yes: finished, no: "
                   "finished, failed: failed}}\n", 8, ("'maybe' is not one of",)),
    "unknown_param_ref": ("  a: {type: step, args: {ticks: $param.tiks}, transitions: {done: "
                          "finished, failed: failed}}\n", 8, ("parameter 'tiks'",
                                                              "declare it")),
    "undeclared_userdata": ("  a: {type: step, args: {ticks: $userdata.m}, transitions: {done: "
                            "finished, failed: failed}}\n", 8, ("userdata 'm'",
                                                                "declare it under")),
    "bad_reference": ("  a: {type: step, args: {ticks: $speed}, transitions: {done: finished,"
                      " failed: failed}}\n", 8, ("not a reference", "$param.NAME")),
    "param_type_mismatch": ("  a: {type: move_to_skill, args: {skill: $param.speed}, "
                            "transitions: {done: finished, failed: failed}}\n", 8,
                            ("(from $param.speed)", "expected a name")),
    "unmapped_outcome": ("  a: {type: step, transitions: {done: finished}}\n", 8,
                         ("outcome 'failed' of state 'a' is not mapped", "add 'failed:")),
    "unknown_outcome": ("  a: {type: step, transitions: {done: finished, failed: failed, "
                        "dne: failed}}\n", 8, ("has no outcome 'dne'", "its outcomes")),
    "unknown_target": ("  a: {type: step, transitions: {done: finishd, failed: failed}}\n", 8,
                       ("goes to 'finishd'", "did you mean 'finished'")),
    "autonomy_for_non_outcome": ("  a:\n    type: step\n    transitions: {done: finished, "
                                 "failed: failed}\n    autonomy: {dun: full}\n", 11,
                                 ("autonomy is given for 'dun'",)),
    "unreachable": (OK + "  b: {type: step, transitions: {done: finished, failed: failed}}\n",
                    9, ("'b' is never reached", "remove it")),
    "unguarded_cycle": ("  a: {type: step, transitions: {done: b, failed: failed}}\n"
                        "  b: {type: choose, transitions: {yes: a, no: finished, failed: "
                        "failed}}\n", 8, ("cycle a -> b -> a", "retry_limit")),
    "self_loop": ("  a: {type: choose, transitions: {yes: a, no: finished, failed: failed}}\n",
                  8, ("cycle a -> a",)),
    "missing_skill": ("  a: {type: move_to_skill, args: {skill: homme}, transitions: {done: "
                      "finished, failed: failed}}\n", 8, ("no skill named 'homme'",
                                                          "cell skills")),
    "skill_wrong_kind": ("  a: {type: move_to_skill, args: {skill: spot}, transitions: {done: "
                         "finished, failed: failed}}\n", 8, ("is a cartesian_pose",
                                                             "joint_pose")),
    "skill_from_param": ("  a: {type: move_to_skill, args: {skill: $param.who}, transitions: "
                         "{done: finished, failed: failed}}\n", -1, ()),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_every_validation_error_has_file_line_and_fix(tmp_path: Path, store: SkillStore,
                                                      case: str) -> None:
    states, line, words = CASES[case]
    problems = _problems(tmp_path, store, states)
    if line < 0:
        assert problems == []
    else:
        _one(problems, line, *words)


def test_retry_limit_or_loop_safe_state_makes_a_cycle_valid(tmp_path: Path,
                                                            store: SkillStore) -> None:
    limited = ("  a: {type: step, retry_limit: 3, transitions: {done: b, failed: failed}}\n"
               "  b: {type: choose, transitions: {yes: a, no: finished, failed: failed}}\n")
    assert _problems(tmp_path, store, limited) == []
    loop_safe = ("  a: {type: poll, args: {times: 3}, transitions: {again: a, done: finished, "
                 "failed: failed}}\n")
    assert _problems(tmp_path, store, loop_safe) == []
    # a cycle with a guarded state plus an inner unguarded one is still reported
    inner = ("  a: {type: step, retry_limit: 1, transitions: {done: b, failed: failed}}\n"
             "  b: {type: choose, transitions: {yes: c, no: a, failed: failed}}\n"
             "  c: {type: choose, transitions: {yes: b, no: finished, failed: failed}}\n")
    _one(_problems(tmp_path, store, inner), 9, "cycle b -> c -> b")


def test_devices_and_components_must_exist_in_the_cell(tmp_path: Path) -> None:
    from typing import ClassVar

    from engine.behaviours.state import ArgSpec, State

    class UseDevice(State):
        ARGS: ClassVar[dict[str, ArgSpec]] = {"device": ArgSpec("device"),
                                              "part": ArgSpec("component")}

    reg = {**registry(), "use": UseDevice}
    ok = tree(tmp_path / "b1", "b", HEAD + "  a: {type: use, args: {device: H1, part: "
              "slot_gripper}, transitions: {done: finished, failed: failed}}\n")
    assert check(ok, registry=reg, cell=default_fake_cell()) == []
    bad = tree(tmp_path / "b2", "b", HEAD + "  a: {type: use, args: {device: H9, part: "
               "slot_grippr}, transitions: {done: finished, failed: failed}}\n")
    problems = [str(p) for p in check(bad, registry=reg, cell=default_fake_cell())]
    _one(problems, 8, "no device 'H9'", "use one of")
    _one(problems, 8, "no component 'slot_grippr'", "did you mean 'slot_gripper'")


SUB = "parameters:\n  t: {type: number}\noutcomes: [ok, bad]\nstates:\n" \
      "  x: {type: step, args: {ticks: $param.t}, transitions: {done: ok, failed: bad}}\n"


def test_sub_behaviour_is_checked_with_its_arguments(tmp_path: Path, store: SkillStore) -> None:
    good = "  a: {type: behaviour, behaviour: sub, args: {t: 2}, transitions: {ok: finished, " \
           "bad: failed}}\n"
    assert _problems(tmp_path, store, good, sub=SUB) == []
    _one(_problems(tmp_path, store, "  a: {type: behaviour, behaviour: sub, args: {t: 2}, "
                   "transitions: {ok: finished}}\n", sub=SUB), 8, "outcome 'bad' of state 'a'")
    _one(_problems(tmp_path, store, "  a: {type: behaviour, behaviour: sub, args: {u: 2}, "
                   "transitions: {ok: finished, bad: failed}}\n", sub=SUB), 8,
         "has no parameter 'u'")
    _one(_problems(tmp_path, store, "  a: {type: behaviour, behaviour: sub, transitions: "
                   "{ok: finished, bad: failed}}\n", sub=SUB), 8, "must give parameter 't'")
    bad_value = "  a: {type: behaviour, behaviour: sub, args: {t: 1.5}, transitions: {ok: " \
                "finished, bad: failed}}\n"
    problems = _problems(tmp_path, store, bad_value, sub=SUB)
    assert any("sub.yaml:5: " in p and "whole number" in p for p in problems), problems


def test_missing_sub_behaviour_and_inclusion_cycle(tmp_path: Path) -> None:
    folder = tmp_path / "behaviours"
    write(folder, "b", HEAD + "  a: {type: behaviour, behaviour: nope, transitions: {ok: "
          "finished}}\n")
    with pytest.raises(BehaviourError, match=r"b\.yaml:8: .*includes behaviour 'nope'"):
        load_tree(folder / "b.yaml")
    write(folder, "loop", "outcomes: [ok]\nstates:\n  a: {type: behaviour, behaviour: loop, "
          "transitions: {ok: ok}}\n")
    with pytest.raises(BehaviourError, match=r"loop\.yaml:3: .*includes itself.*fix: break"):
        load_tree(folder / "loop.yaml")


def test_run_parameters_are_checked(tmp_path: Path, store: SkillStore) -> None:
    b = tree(tmp_path / "behaviours", "b", HEAD + "  a: {type: move_to_skill, args: {skill: "
             "$param.who}, transitions: {done: finished, failed: failed}}\n")
    problems = [str(p) for p in check(b, registry=registry(), skills=StoreSkills(store),
                                      params={"who": "nobody", "speeed": 1})]
    assert any("no skill named 'nobody'" in p for p in problems)
    assert any("has no parameter 'speeed'" in p and "did you mean 'speed'" in p
               for p in problems)


def test_library_registry_is_the_default() -> None:
    reg = default_registry()
    assert {"wait", "confirm", "set_userdata", "measure"} <= set(reg)


def test_validating_200_states_is_fast(tmp_path: Path, store: SkillStore) -> None:
    lines = [f"  s{i}: {{type: move_to_skill, args: {{skill: home}}, transitions: {{done: "
             f"s{i + 1}, failed: failed}}}}" for i in range(199)]
    lines.append("  s199: {type: step, transitions: {done: finished, failed: failed}}")
    path = write(tmp_path / "behaviours", "big", HEAD + "\n".join(lines) + "\n")
    t0 = time.perf_counter()
    b = load_tree(path)
    assert check(b, registry=registry(), skills=StoreSkills(store),
                 cell=default_fake_cell()) == []
    assert time.perf_counter() - t0 < 2.0  # generous in tests; the benchmark reports the figure


def test_file_parameter_must_exist(tmp_path: Path) -> None:
    text = "parameters:\n  plan: {type: file, default: plans/x07.yaml}\noutcomes: [ok]\n" \
           "states:\n  a: {type: step, transitions: {done: ok, failed: ok}}\n"
    b = tree(tmp_path / "behaviours", "b", text)
    problems = [str(p) for p in check(b, registry=registry())]
    assert any("b.yaml:2: " in p and "plans/x07.yaml" in p and "does not exist" in p
               for p in problems), problems
    (tmp_path / "behaviours" / "plans").mkdir()
    (tmp_path / "behaviours" / "plans" / "x07.yaml").write_text("{}")
    assert check(b, registry=registry()) == []
