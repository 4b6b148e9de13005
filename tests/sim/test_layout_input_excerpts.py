"""A layout problem or search file with a long bad value is refused with an excerpt of it."""

from __future__ import annotations

import pytest

from engine.errors import EngineError
from sim.layout.errors import ProblemError
from sim.layout.problem import problem_from_dict
from sim.search.spec import search_from_dict


def test_a_long_bad_value_in_a_layout_problem_is_quoted_as_an_excerpt() -> None:
    value = "h" * 5000
    with pytest.raises(ProblemError) as info:
        problem_from_dict({"hexapods": value, "workpieces": []})
    text = str(info.value)
    assert value not in text and "(5000 characters)" in text and len(text) < 300, text[:300]


def test_a_long_bad_value_in_a_search_file_is_quoted_as_an_excerpt() -> None:
    value = "t" * 5000
    with pytest.raises(EngineError) as info:
        search_from_dict({"sequence": "headlight_x07", "component": "tool_rack",
                          "teach": value, "grid": {"x": [0.0], "y": [0.0]}})
    text = str(info.value)
    assert value not in text and "characters)" in text and len(text) < 300, text[:300]
