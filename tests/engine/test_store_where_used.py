"""Where-used look-up of skill names in behaviour YAML files."""

from __future__ import annotations

from pathlib import Path

from engine.where_used import find_references

BEHAVIOUR = """\
name: insert_peg
states:
  - name: approach
    skill: approach          # the state shares the skill's name: both are references
  - name: grasp
    skill: grasp_peg
    params: {retreat: approach_back, speed: 0.5}
  - name: done
    next: [approach, end]
approach: 3                  # a key, not a value: not a reference
"""


def test_values_equal_to_the_name_are_found_with_lines(tmp_path: Path) -> None:
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "insert.yaml").write_text(BEHAVIOUR)
    (tmp_path / "other.yml").write_text("steps: [grasp_peg]\n")
    (tmp_path / "notes.txt").write_text("approach\n")
    result = find_references(tmp_path, "approach")
    assert [(r.path.name, r.line) for r in result.references] == [
        ("insert.yaml", 3), ("insert.yaml", 4), ("insert.yaml", 9)]
    assert result.references[1].key == "states[0].skill"
    assert result.used and not result.unreadable
    grasp = find_references(tmp_path, "grasp_peg")
    assert [(r.path.name, r.line, r.column) for r in grasp.references] == [
        ("other.yml", 1, 9), ("insert.yaml", 6, 12)]   # sorted by path
    assert not find_references(tmp_path, "approach_").used
    assert not find_references(tmp_path, "0.5").used   # numbers are not names


def test_broken_files_are_reported_and_missing_folder_is_empty(tmp_path: Path) -> None:
    (tmp_path / "bad.yaml").write_text("a: [unclosed\n")
    (tmp_path / "ok.yaml").write_text("---\nskill: x\n---\n- x\n")
    result = find_references(tmp_path, "x")
    assert [r.key for r in result.references] == ["[0].skill", "[1][0]"]
    assert [p.name for p, _ in result.unreadable] == ["bad.yaml"]
    assert find_references(tmp_path / "nope", "x").references == []
