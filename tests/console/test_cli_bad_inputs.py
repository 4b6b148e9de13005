"""Bad input to the skill commands is one line with the right exit code, never a traceback
(issue 16, item 6): figure files, export files, stored demonstrations, rollout steps."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from console.cli import cell
from console.commands import skills as skills_commands
from engine.store import Skill, SkillStore
from skills import DMP
from skills.ptp import minimum_jerk


@pytest.fixture
def home(tmp_path: Path) -> Path:
    root = tmp_path / "ws"
    store = SkillStore(root / "store")
    t = np.linspace(0.0, 2.0, 101)
    y = minimum_jerk(np.zeros(2), np.array([0.3, -0.2]), 2.0, t).y
    store.put(Skill.from_object("reach", DMP.fit(t, y, 10)),
              demonstration={"t": t.tolist(), "y": y.tolist(), "columns": ["q1", "q2"]})
    return root


def _cli(home: Path, *args: str) -> tuple[int, str, str]:
    r = CliRunner().invoke(cell, [*args, "--home", str(home)])
    assert r.exception is None or isinstance(r.exception, SystemExit), r.exception
    return r.exit_code, r.stdout, r.stderr


def _one_line(err: str) -> str:
    assert err.count("\n") == 1 and err.startswith("error: "), err
    return err


@pytest.mark.parametrize("name, words", [
    ("plot.txt", "expected a file ending in .png or .svg or .pdf"),
    ("missing/plot.png", "does not exist; create it first"),
])
def test_plot_output_is_checked_before_plotting(home: Path, tmp_path: Path, name: str,
                                                words: str) -> None:
    code, _, err = _cli(home, "skills", "plot", "reach", "--out", str(tmp_path / name))
    assert code == 2 and words in _one_line(err)
    code, _, err = _cli(home, "skills", "plot", "reach", "--out", str(tmp_path / "ok.svg"))
    assert code == 0 and (tmp_path / "ok.svg").stat().st_size > 1000


def test_a_malformed_stored_demonstration_is_a_clear_error(home: Path, tmp_path: Path) -> None:
    store = SkillStore(home / "store")
    skill = store.get("reach")
    store.put(Skill("reach2", skill.kind, skill.payload), demonstration={"t": [0.0, 1.0]})
    code, _, err = _cli(home, "skills", "plot", "reach2", "--out", str(tmp_path / "x.png"))
    assert code == 2 and "the stored demonstration of reach2 lacks 'columns'" in _one_line(err)


def _export(home: Path, tmp_path: Path) -> dict:
    out = tmp_path / "export.json"
    assert _cli(home, "skills", "export", "reach", "--out", str(out))[0] == 0
    return json.loads(out.read_text())


@pytest.mark.parametrize("content, words", [
    (b"\xff\xfe{}", "is not UTF-8 text"),
    (b"[" * 100_000 + b"]" * 100_000, "nested too deeply"),
    (b"{not json", "is not JSON"),
])
def test_unreadable_export_files_are_refused(home: Path, tmp_path: Path, content: bytes,
                                             words: str) -> None:
    path = tmp_path / "in.json"
    path.write_bytes(content)
    code, _, err = _cli(home, "skills", "import", str(path))
    assert code == 2 and words in _one_line(err)


def test_a_huge_integer_in_an_export_is_refused(home: Path, tmp_path: Path) -> None:
    doc = _export(home, tmp_path)
    doc["skills"][0]["name"] = "reach_big"
    doc["skills"][0]["payload"]["weights"][0][0] = 10 ** 400
    path = tmp_path / "big.json"
    path.write_text(json.dumps(doc))
    code, _, err = _cli(home, "skills", "import", str(path))
    assert code == 2 and "integer of 401 digits" in _one_line(err)
    assert "reach_big" not in SkillStore(home / "store")


def test_an_export_larger_than_the_limit_is_refused_before_reading(
        home: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(skills_commands, "MAX_EXPORT_BYTES", 1000)
    path = tmp_path / "big.json"
    path.write_text(" " * 5000 + "{}")
    code, _, err = _cli(home, "skills", "import", str(path))
    assert code == 2
    assert "5,002 bytes, more than the 1000 bytes an export may have" in _one_line(err)


def test_rollout_with_a_step_that_is_too_fine(home: Path, tmp_path: Path) -> None:
    code, _, err = _cli(home, "skills", "rollout", "reach", "--dt", "1e-9", "--out",
                        str(tmp_path / "r.csv"))
    assert code == 2 and "use --dt" in _one_line(err)


def test_fit_refuses_an_endless_file_after_the_cap(home: Path) -> None:
    code, _, err = _cli(home, "skills", "fit", "/dev/zero", "--name", "z")
    assert code == 2 and "more than the 32 MiB a demonstration file may have" in _one_line(err)


def test_fit_refuses_an_oversized_csv_before_reading_it(home: Path, tmp_path: Path,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    from console import csvio

    monkeypatch.setattr(csvio, "MAX_CSV_BYTES", 2 * 2**20)
    path = tmp_path / "big.csv"
    path.write_text("t,q1\n" + "0.0,0.0\n" * 400_000)
    code, _, err = _cli(home, "skills", "fit", str(path), "--name", "big")
    assert code == 2 and "is 3 MiB, more than the 2 MiB" in _one_line(err)
    path.write_bytes(b"t,q1\n0,\xff\n")
    code, _, err = _cli(home, "skills", "fit", str(path), "--name", "big")
    assert code == 2 and "is not UTF-8 text" in _one_line(err)


def test_a_very_long_error_is_cut_and_says_how_much_was_left_out() -> None:
    from console.commands._common import MAX_ERROR_CHARS, capped

    long = "pauses at " + ", ".join(f"t = {k * 0.01:.2f} s" for k in range(6000))
    short = capped(long)
    assert len(short) < MAX_ERROR_CHARS + 80 and short.endswith("more characters; --json has all)")
    assert capped("a\nb") == "a\nb"
