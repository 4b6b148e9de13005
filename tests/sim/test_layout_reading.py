"""The safe reader and the limits of layout inputs (sim.layout.reading), and the time limit of a
layout job run by the real job runner (issue 16, item 2): random text and numbers never crash,
they are a problem or a ProblemError."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from engine.jobs import JobContext, JobQueue
from engine.operations.layout_jobs import run_layout
from engine.store import Database
from sim.layout.errors import ProblemError
from sim.layout.jobs import layout_params, optimise_job
from sim.layout.modular import modular_problem
from sim.layout.problem import problem_from_dict, problem_to_dict
from sim.layout.reading import (
    MAX_NODES,
    LayoutLimits,
    layout_limits,
    read_capped,
    yaml_from_text,
)
from sim.layout.solution import LayoutSolution

PROBLEM = problem_to_dict(modular_problem(2, 3, seed=0, bases="planar", base_box=None,
                                          min_base_distance=0.28))


def test_yaml_reader_equals_safe_load_on_plain_files() -> None:
    text = yaml.safe_dump(PROBLEM)
    assert yaml_from_text(text, "p") == yaml.safe_load(text)
    shared = "a: &x [1, 2.5, true, null, text]\nb: *x\n"       # a small alias is fine
    assert yaml_from_text(shared, "p") == {"a": [1, 2.5, True, None, "text"],
                                           "b": [1, 2.5, True, None, "text"]}


def test_alias_bomb_and_recursive_alias_stop_at_the_node_limit() -> None:
    lines = ["l0: &l0 [a, a, a, a, a, a, a, a, a, a]"]
    lines += [f"l{k}: &l{k} [" + ", ".join([f"*l{k - 1}"] * 10) + "]" for k in range(1, 9)]
    t0 = time.perf_counter()
    with pytest.raises(ProblemError, match=f"more than {MAX_NODES:,} values"):
        yaml_from_text("\n".join(lines), "bomb.yaml")
    assert time.perf_counter() - t0 < 30.0
    with pytest.raises(ProblemError, match="levels"):
        yaml_from_text("a: &a [*a]\n", "loop.yaml")


def test_limits_come_from_the_environment() -> None:
    assert layout_limits({}) == LayoutLimits()
    assert layout_limits({"CELL_LAYOUT_MAX_STARTS": "5000"}).max_starts == 5000
    with pytest.raises(ProblemError, match=r"\$CELL_LAYOUT_MAX_HEXAPODS must be a positive"):
        layout_limits({"CELL_LAYOUT_MAX_HEXAPODS": "-3"})
    small = LayoutLimits(max_workpieces=1)
    with pytest.raises(ProblemError, match="workpieces: expected at most 1 entries, got 2"):
        problem_from_dict(PROBLEM, limits=small)


def test_read_capped_refuses_before_reading(tmp_path: Path) -> None:
    path = tmp_path / "big.yaml"
    path.write_bytes(b"x" * 2000)
    with pytest.raises(ProblemError, match="is 2,000 bytes, more than the 1,000 bytes"):
        read_capped(path, "problem file", 1000)
    assert read_capped(path, "problem file", 2000) == b"x" * 2000
    with pytest.raises(ProblemError, match="expected a problem file, got a folder"):
        read_capped(tmp_path, "problem file")


@settings(max_examples=200, deadline=None)
@given(st.text(alphabet=st.characters(codec="utf-8"), max_size=300))
def test_random_text_is_a_value_or_a_problem_error(text: str) -> None:
    try:
        value = yaml_from_text(text, "random.yaml")
    except ProblemError as exc:
        assert "\n" not in str(exc)
        return
    try:
        problem_from_dict(value)
    except ProblemError as exc:
        assert "\n" not in str(exc)


numbers = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(),
                    st.text(max_size=5), st.none(), st.booleans())


@settings(max_examples=150, deadline=None)
@given(st.sampled_from(["desired_pose", "initial_pose"]), st.lists(numbers, max_size=7),
       st.one_of(st.integers(), st.floats(), st.text(max_size=4)))
def test_random_numbers_are_a_problem_or_a_problem_error(key: str, pose: list[Any],
                                                         starts: Any) -> None:
    doc: dict[str, Any] = json.loads(json.dumps(PROBLEM))
    doc["workpieces"][0][key] = pose
    doc["solver"]["starts"] = starts
    try:
        problem = problem_from_dict(doc)
    except ProblemError as exc:
        assert "\n" not in str(exc)
        return
    w = problem.workpieces[0]
    assert np.all(np.abs(getattr(w, key)[:3]) <= 100.0) and 1 <= problem.starts <= 1000


@settings(max_examples=100, deadline=None)
@given(st.lists(st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(),
                          st.text(max_size=3)), min_size=6, max_size=6))
def test_random_solution_bases_are_a_solution_or_a_problem_error(base: list[Any]) -> None:
    doc = {"status": "optimal", "hexapods": [{"name": "H1", "base": base}],
           "workpieces": [{"name": "W", "pose": [0.0] * 6, "theta": [0.0],
                           "top_plates": [[0.0] * 6]}]}
    try:
        sol = LayoutSolution.from_dict(doc)
    except ProblemError:
        return
    assert np.all(np.abs(sol.bases[:, :3]) <= 100.0)


def test_the_layout_job_honours_the_time_limit(tmp_path: Path) -> None:
    doc: dict[str, Any] = json.loads(json.dumps(PROBLEM))
    doc["solver"].update(starts=200, time_limit=0.3)
    path = tmp_path / "p.yaml"
    path.write_text(yaml.safe_dump(doc))
    params, _ = layout_params(path)
    queue = JobQueue(Database(tmp_path / "store"))
    job = queue.submit("layout", params)
    claim = queue.pick("test-worker")
    assert claim is not None and claim.job_id == job.id
    t0 = time.perf_counter()
    result = run_layout(JobContext(queue, claim, min_interval=0.0), optimise=optimise_job)
    assert time.perf_counter() - t0 < 10.0
    assert result["status"] == "time_limit" and result["extra"]["time_limit"]["starts"] == 200
    assert len(result["hexapods"]) == 3            # the best layout so far is kept
    last = queue.progress_history(job.id)[-1]["message"]
    assert last.startswith("done: time_limit")


@pytest.mark.parametrize(("written", "value"), [
    ("3e-5", 3e-5), ("1.5e3", 1500.0), ("-2E+2", -200.0), ("'3e-5'", "3e-5"), ("1.0e-3", 1e-3),
])
def test_numbers_in_exponent_form_are_numbers_as_in_yaml_1_2(written: str, value: object) -> None:
    got = yaml_from_text(f"x: {written}\n", "problem.yaml")["x"]
    assert got == value and type(got) is type(value)
