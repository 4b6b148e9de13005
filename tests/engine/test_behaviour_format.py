"""The behaviour YAML format: parsing, every structural error with file:line and fix, fuzzing."""

from __future__ import annotations

import re
import textwrap
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from engine.behaviours.format import coerce_param, parse_behaviour
from engine.behaviours.schema import BehaviourError, ParamSpec, Ref
from engine.errors import BadInput

GOOD = """\
behaviour: demo
description: a test
parameters:
  speed: {type: number, default: 0.5, min: 0.1, max: 2}
  variant: {type: enum, choices: [x07, x82], default: x07}
  check: {type: bool, default: true}
  label: {type: text, default: "$$5"}
  plan: {type: file, default: plans/x07.yaml}
userdata:
  tries: 0
outcomes: [finished, failed]
states:
  first:
    type: step
    args: {ticks: $param.speed, note: $$literal, who: $userdata.tries}
    transitions: {done: second, failed: failed}
    autonomy: {done: high}
  second:
    type: step
    retry_limit: 2
    transitions: {done: finished, failed: failed}
"""


def _parse(text: str) -> object:
    return parse_behaviour(textwrap.dedent(text), "b.yaml")


def test_parses_every_section_with_lines() -> None:
    b = parse_behaviour(GOOD, "demo.yaml")
    assert b.name == "demo" and b.outcomes == ("finished", "failed")
    assert b.initial == "first" and list(b.states) == ["first", "second"]
    assert b.parameters["variant"].choices == ("x07", "x82")
    assert b.parameters["speed"].min == 0.1 and b.parameters["speed"].default == 0.5
    first = b.states["first"]
    assert first.args["ticks"] == Ref("param", "speed")
    assert first.args["who"] == Ref("userdata", "tries")
    assert first.args["note"] == "$literal"
    assert first.autonomy == {"done": "high"} and first.required_autonomy("failed") == "off"
    assert b.states["second"].retry_limit == 2
    assert first.where.line == 13 and first.at("transitions.done").line == 16
    assert b.userdata == {"tries": 0}
    assert b.defaults()["label"] == "$$5"  # parameter defaults are not references


BAD = {
    "yaml_syntax": ("outcomes: [a, b\nstates: {}\n", 2, "YAML syntax"),
    "not_mapping": ("- a\n- b\n", 1, "start the file"),
    "no_outcomes": ("states:\n  a: {type: step, transitions: {done: a}}\n", 1, "outcomes:"),
    "no_states": ("outcomes: [ok]\n", 1, "add 'states:'"),
    "empty_states": ("outcomes: [ok]\nstates: {}\n", 2, "add 'states:'"),
    "unknown_top_key": ("outcomes: [ok]\nstats: {}\nstates:\n  a: {type: s, transitions: "
                        "{done: ok}}\n", 2, "did you mean 'states'"),
    "duplicate_key": ("outcomes: [ok]\nstates:\n  a: {type: s, transitions: {done: ok}}\n"
                      "  a: {type: s, transitions: {done: ok}}\n", 4, "remove or rename"),
    "bad_state_name": ("outcomes: [ok]\nstates:\n  1st: {type: s, transitions: {done: ok}}\n",
                       3, "letters, digits"),
    "no_type": ("outcomes: [ok]\nstates:\n  a: {transitions: {done: ok}}\n", 3, "add 'type:'"),
    "no_transitions": ("outcomes: [ok]\nstates:\n  a: {type: s}\n", 3, "add 'transitions:'"),
    "bad_autonomy": ("outcomes: [ok]\nstates:\n  a:\n    type: s\n    transitions: {done: ok}"
                     "\n    autonomy: {done: max}\n", 6, "use one of ['off'"),
    "bad_retry": ("outcomes: [ok]\nstates:\n  a:\n    type: s\n    retry_limit: -1\n"
                  "    transitions: {done: ok}\n", 5, "retry_limit: 3"),
    "enum_no_choices": ("parameters:\n  v: {type: enum}\noutcomes: [ok]\nstates:\n  a: "
                        "{type: s, transitions: {done: ok}}\n", 2, "choices: [x07"),
    "default_out_of_range": ("parameters:\n  v: {type: number, default: 5, max: 1}\noutcomes:"
                             " [ok]\nstates:\n  a: {type: s, transitions: {done: ok}}\n", 2,
                             "<= 1"),
    "unknown_param_type": ("parameters:\n  v: {type: colour}\noutcomes: [ok]\nstates:\n  a: "
                           "{type: s, transitions: {done: ok}}\n", 2, "use one of ['enum'"),
    "enum_default_not_choice": ("parameters:\n  v: {type: enum, choices: [a, b], default: c}"
                                "\noutcomes: [ok]\nstates:\n  a: {type: s, transitions: "
                                "{done: ok}}\n", 2, "use one of ['a', 'b']"),
    "state_is_outcome": ("outcomes: [ok]\nstates:\n  ok: {type: s, transitions: {done: ok}}\n",
                         3, "rename the state"),
    "two_documents": ("outcomes: [ok]\n---\noutcomes: [ok]\n", 3, "exactly one behaviour"),
    "empty_file": ("", 1, "exactly one behaviour"),
    "tagged_value": ("outcomes: [ok]\nstates:\n  a:\n    type: s\n    args: {when: 2001-01-01}"
                     "\n    transitions: {done: ok}\n", 5, "quote dates"),
    "non_finite": ("outcomes: [ok]\nstates:\n  a:\n    type: s\n    args: {x: .nan}\n"
                   "    transitions: {done: ok}\n", 5, "finite number"),
    "sub_without_name": ("outcomes: [ok]\nstates:\n  a: {type: behaviour, transitions: "
                         "{done: ok}}\n", 3, "add 'behaviour: NAME'"),
    "behaviour_key_on_plain_state": ("outcomes: [ok]\nstates:\n  a: {type: s, behaviour: x, "
                                     "transitions: {done: ok}}\n", 3, "use 'type: behaviour'"),
    "bad_target": ("outcomes: [ok]\nstates:\n  a: {type: s, transitions: {done: [x]}}\n", 3,
                   "write a name"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_every_structural_error_names_file_line_and_fix(case: str) -> None:
    text, line, fix = BAD[case]
    with pytest.raises(BehaviourError) as err:
        parse_behaviour(text, "b.yaml")
    problems = err.value.problems
    assert problems, case
    assert any(p.where.line == line and fix in p.fix for p in problems), \
        [str(p) for p in problems]
    assert re.match(r"^b\.yaml:\d+: .+; fix: .+", str(err.value))


def test_several_problems_are_reported_together() -> None:
    text = ("outcomes: [ok]\nstates:\n  a: {type: s}\n  b: {transitions: {done: ok}}\n")
    with pytest.raises(BehaviourError) as err:
        parse_behaviour(text, "b.yaml")
    assert {p.where.line for p in err.value.problems} == {3, 4}


def test_coerce_param_from_the_command_line() -> None:
    num = ParamSpec("speed", "number", 0.5, min=0.0, max=1.0)
    assert coerce_param(num, "0.25") == 0.25 and coerce_param(num, "1") == 1
    assert coerce_param(ParamSpec("b", "bool"), "yes") is True
    assert coerce_param(ParamSpec("v", "enum", choices=("a", "b")), "b") == "b"
    for spec, raw in ((num, "fast"), (num, "2"), (ParamSpec("b", "bool"), "maybe"),
                      (ParamSpec("v", "enum", choices=("a",)), "z")):
        with pytest.raises(BadInput, match="--param"):
            coerce_param(spec, raw)


# -- fuzzing: a clear BehaviourError, never a traceback ------------------------------------

FUZZ = settings(max_examples=60, deadline=None,
                suppress_health_check=[HealthCheck.too_slow])


def _must_be_clear(text: str) -> None:
    try:
        parse_behaviour(text, "fuzz.yaml")
    except BehaviourError as exc:
        assert exc.problems and all(p.fix and p.message for p in exc.problems)
        assert str(exc).startswith("fuzz.yaml")


@FUZZ
@given(st.text(max_size=300))
def test_random_text_gives_a_clear_error(text: str) -> None:
    _must_be_clear(text)


@FUZZ
@given(st.text(alphabet="{}[]:,-#&*!|>'\"%@` \n\tab1.$", max_size=200))
def test_yaml_punctuation_soup_gives_a_clear_error(text: str) -> None:
    _must_be_clear(text)


_scalars = st.one_of(st.none(), st.booleans(), st.integers(), st.floats(allow_nan=True),
                     st.text(max_size=8), st.sampled_from(["$param.x", "$userdata.y", "$bad",
                                                           "type", "states", "done"]))
_values = st.recursive(_scalars, lambda kids: st.one_of(
    st.lists(kids, max_size=4),
    st.dictionaries(st.sampled_from(["type", "args", "transitions", "states", "outcomes",
                                     "parameters", "default", "choices", "autonomy",
                                     "retry_limit", "behaviour", "x", "done"]), kids,
                    max_size=5)), max_leaves=25)


@FUZZ
@given(_values)
def test_random_structures_give_a_clear_error(value: object) -> None:
    _must_be_clear(yaml.safe_dump(value, allow_unicode=True))


@FUZZ
@given(st.data())
def test_garbled_valid_file_gives_a_clear_error(data: st.DataObject) -> None:
    text = GOOD
    for _ in range(data.draw(st.integers(1, 6))):
        i = data.draw(st.integers(0, len(text)))
        j = data.draw(st.integers(i, min(len(text), i + 10)))
        text = text[:i] + data.draw(st.text(max_size=6)) + text[j:]
    _must_be_clear(text)


def test_alias_bomb_is_refused(tmp_path: Path) -> None:
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x]"]
    lines += [f"a{i}: &a{i} [*a{i - 1}, *a{i - 1}, *a{i - 1}, *a{i - 1}, *a{i - 1}, *a{i - 1}]"
              for i in range(1, 10)]
    text = "userdata:\n" + "\n".join("  " + s for s in lines) + \
        "\noutcomes: [ok]\nstates:\n  a: {type: s, transitions: {done: ok}}\n"
    with pytest.raises(BehaviourError, match="too deeply or too large"):
        parse_behaviour(text, "bomb.yaml")


@pytest.mark.parametrize(("written", "value"), [
    ("1e12", 1e12), ("-2E-3", -2e-3), ("+5e0", 5.0), ("1.5e3", 1500.0), ("'1e12'", "1e12"),
    ('"3e2"', "3e2"), ("1e", "1e"),
])
def test_exponent_numbers_without_a_dot_are_numbers_unless_quoted(written: str,
                                                                 value: object) -> None:
    b = parse_behaviour(GOOD.replace("who: $userdata.tries", f"who: {written}"), "demo.yaml")
    got = b.states["first"].args["who"]
    assert got == value and type(got) is type(value)
