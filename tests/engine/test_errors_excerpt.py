"""Error messages quote an excerpt of an operator's input, never the whole of a long one."""

from __future__ import annotations

from pathlib import Path

import pytest

from engine.behaviours.format import load_tree
from engine.behaviours.schema import BehaviourError
from engine.errors import EXCERPT_LIMIT, EngineError, excerpt
from engine.store import Skill, SkillStore


def test_a_short_input_is_quoted_as_repr_and_a_long_one_cut() -> None:
    assert excerpt("home") == "'home'" and excerpt(3.5) == "3.5" and excerpt(None) == "None"
    assert excerpt("a" * EXCERPT_LIMIT) == repr("a" * EXCERPT_LIMIT)
    long = "a" * 300
    assert excerpt(long) == f"{'a' * EXCERPT_LIMIT!r}… (300 characters)"
    assert excerpt(long, 10, quote=False) == "aaaaaaaaaa… (300 characters)"
    assert excerpt("fast", quote=False) == "fast"
    assert excerpt(list(range(100))).endswith("characters)") and len(excerpt(list(range(100)))) < 70
    assert excerpt("bad\nline") == repr("bad\nline")        # control characters escaped


@pytest.mark.parametrize("name", ["x" * 5000, "a/" + "b" * 5000, " " + "c" * 5000])
def test_store_errors_quote_a_long_name_as_an_excerpt(tmp_path: Path, name: str) -> None:
    store = SkillStore(tmp_path / "store")
    for action in (lambda: store.get(name),
                   lambda: store.put(Skill(name, "joint_pose", {"q": [0.0] * 7}))):
        with pytest.raises(EngineError) as info:
            action()
        assert len(str(info.value)) < 300 and name not in str(info.value), str(info.value)


@pytest.mark.parametrize("body", [
    "behaviour: '{value}!'\noutcomes: [finished]\nstates:\n  a:\n    type: wait\n"
    "    transitions: {{done: finished}}\n",
    "parameters:\n  p: {{type: number, default: '{value}'}}\noutcomes: [finished]\n"
    "states:\n  a:\n    type: wait\n    transitions: {{done: finished}}\n"])
def test_a_behaviour_file_with_a_long_value_is_quoted_as_an_excerpt(tmp_path: Path,
                                                                      body: str) -> None:
    value = "z" * 4000
    path = tmp_path / "long.yaml"
    path.write_text(body.format(value=value))
    with pytest.raises(BehaviourError) as info:
        load_tree(path, tmp_path)
    text = str(info.value)
    assert value not in text and "characters)" in text and len(text) < 600, text[:600]
