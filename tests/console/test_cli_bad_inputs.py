"""Bad input to the skill commands is one line with the right exit code, never a traceback
(issue 16, item 6): figure files, export files, stored demonstrations, rollout steps."""

from __future__ import annotations

import json
import unicodedata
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


# --- the rest of issue 16's section 6 and section 2, one row per case -----------------------
#: A case: (id, arguments after ``cell`` -- ``{home}``, ``{tmp}`` and the files of
#: :func:`_case_files` filled in --, exit code, a fragment of stderr (or of stdout where the
#: command answers there), whether stderr is one ``error:`` line (``cell check`` lists the
#: problems one per line, then one ``error:`` line).
Row = tuple[str, list[str], int, str, bool]

ROWS: list[Row] = [
    ("aldmp fit of values ~1e300", ["skills", "fit", "{huge}", "--name", "h"], 2,
     "Expected positions of at most 1e+06 (m or rad), got 1e+300", True),
    ("dmp fit of values ~1e300", ["skills", "fit", "{huge}", "--name", "h", "--kind", "dmp"],
     2, "got 1e+300", True),
    ("rollout --dt 1e-300", ["skills", "rollout", "reach", "--dt", "1e-300", "--out",
                             "{tmp}/r.csv"], 2, "use --dt 2e-06 or larger", True),
    ("rollout of a ptp skill with v_max 1e-300", ["skills", "rollout", "slow_ptp", "--out",
                                                  "{tmp}/r.csv"], 2,
     "its limits are too small", True),
    ("run nosuch", ["run", "nosuch", "--cell", "fake"], 3, "no behaviour named 'nosuch'", True),
    ("graph nosuch", ["graph", "nosuch"], 3, "no behaviour named 'nosuch'", True),
    ("graph of an invalid behaviour", ["graph", "invalid"], 2, "the behaviour is not valid",
     True),
    ("server status without a server", ["server", "status"], 3, "no cell server runs", False),
    ("server stop without a server", ["server", "stop"], 3, "no cell server runs", True),
    ("non-UTF-8 behaviour YAML", ["check", "{nonutf8_yaml}", "--cell", "fake"], 2,
     "is not UTF-8 text", False),
    ("duplicate YAML keys", ["check", "{dup_yaml}", "--cell", "fake"], 2,
     "has the key 'behaviour' twice", False),
    ("skill name *", ["skills", "import", "{star}"], 2, "contains '*' at position 0", True),
    ("skill name -dash", ["skills", "import", "{dash}"], 2, "must start with a letter", True),
    ("a 200-sample demonstration lasting 1e-12 s", ["skills", "fit", "{instant}", "--name",
                                                    "s"], 2, "lasting at least 0.001 s", True),
    ("joint values of 1e300 in an export", ["skills", "import", "{far_joints}"], 2,
     "at most 1e+06 is accepted", True),
    ("duration 1e308 in an export", ["skills", "import", "{long_dmp}"], 2,
     "a skill lasts at most 3600 s", True),
    ("extra payload keys in an export", ["skills", "import", "{extra_key}"], 2,
     "unknown key 'surprise'", True),
    ("written_at not a date in an export", ["skills", "import", "{bad_date}"], 2,
     "written_at must be a UTC ISO 8601 time", True),
    ("behaviour YAML with seconds: 1e12 (a number, as in YAML 1.2)",
     ["check", "{big_wait}", "--cell", "fake"], 0, "ok (1 states)", False),
]


def _export_of(home: Path, tmp_path: Path, name: str, change: dict) -> str:
    doc = json.loads(json.dumps(_export(home, tmp_path)))
    skill = doc["skills"][0]
    skill["name"] = name
    for key, value in change.items():
        if key == "payload":
            skill["payload"].update(value)
        else:
            skill[key] = value
    path = tmp_path / f"export-{len(list(tmp_path.glob('export-*')))}.json"
    path.write_text(json.dumps(doc, ensure_ascii=False))
    return str(path)


def _case_files(home: Path, tmp_path: Path) -> dict[str, str]:
    """The inputs the rows name, written into ``tmp_path`` (and ``home``)."""
    store = SkillStore(home / "store")
    store.put(Skill("slow_ptp", "ptp", {"space": "joint", "goal": [0.3, -0.2],
                                        "start": [0.0, 0.0], "profile": "trapezoidal",
                                        "v_max": 1e-300, "a_max": 1.0}))
    (home / "behaviours").mkdir(exist_ok=True)
    wait = ("  a:\n    type: wait\n    args: {{seconds: {s}}}\n"
            "    transitions: {{done: finished, failed: finished}}\n")
    (home / "behaviours" / "invalid.yaml").write_text(
        "behaviour: invalid\noutcomes: [finished]\nstates:\n"
        "  a:\n    type: wait\n    args: {seconds: 1}\n    transitions: {done: nowhere}\n")
    files = {"home": str(home), "tmp": str(tmp_path)}
    t = np.linspace(0.0, 2.0, 101)
    (tmp_path / "huge.csv").write_text("t,q1,q2\n" + "".join(f"{v},1e300,1e300\n" for v in t))
    instant = np.linspace(0.0, 1e-12, 200)
    (tmp_path / "instant.csv").write_text("t,q1,q2\n" + "".join(
        f"{float(v)!r},{k / 2000},{k / 2000}\n" for k, v in enumerate(instant)))
    (tmp_path / "nonutf8.yaml").write_bytes(b"behaviour: \xff\n")
    (tmp_path / "dup.yaml").write_text("behaviour: dup\nbehaviour: dup2\noutcomes: [finished]\n"
                                       "states:\n" + wait.format(s=1))
    (tmp_path / "big_wait.yaml").write_text("behaviour: big_wait\noutcomes: [finished]\n"
                                            "states:\n" + wait.format(s="1e12"))
    files.update({k: str(tmp_path / f) for k, f in [
        ("huge", "huge.csv"), ("instant", "instant.csv"), ("nonutf8_yaml", "nonutf8.yaml"),
        ("dup_yaml", "dup.yaml"), ("big_wait", "big_wait.yaml")]})
    files["star"] = _export_of(home, tmp_path, "*", {})
    files["dash"] = _export_of(home, tmp_path, "-dash", {})
    files["far_joints"] = _export_of(home, tmp_path, "far", {"payload": {
        "start": [1e300, 1e300], "goal": [1e300, 1e300]}})
    files["long_dmp"] = _export_of(home, tmp_path, "long", {"payload": {"duration": 1e308}})
    files["extra_key"] = _export_of(home, tmp_path, "extra", {"payload": {"surprise": 1}})
    files["bad_date"] = _export_of(home, tmp_path, "dated", {"written_at": "not a date"})
    return files


def _check_row(home: Path, tmp_path: Path, row: Row) -> None:
    _, args, code, words, one_line = row
    files = _case_files(home, tmp_path)
    filled = [a.format(**files) for a in args]
    r = CliRunner().invoke(cell, [*filled, "--home", str(home)])
    assert r.exception is None or isinstance(r.exception, SystemExit), r.exception
    assert "Traceback" not in r.stderr
    assert r.exit_code == code, (r.exit_code, r.stdout, r.stderr)
    assert words in r.stderr + r.stdout, (r.stdout, r.stderr)
    if code and one_line:
        _one_line(r.stderr)
    elif code and r.stderr:
        assert r.stderr.splitlines()[-1].startswith("error: "), r.stderr


@pytest.mark.parametrize("row", ROWS, ids=[r[0] for r in ROWS])
def test_each_case_is_one_line_with_its_exit_code(home: Path, tmp_path: Path, row: Row) -> None:
    _check_row(home, tmp_path, row)


def test_nfc_and_nfd_forms_of_a_name_are_one_skill(home: Path, tmp_path: Path) -> None:
    nfc, nfd = (unicodedata.normalize(f, "caf\u00e9") for f in ("NFC", "NFD"))
    assert _cli(home, "skills", "import", _export_of(home, tmp_path, nfc, {}))[0] == 0
    code, out, err = _cli(home, "skills", "show", nfd)
    assert code == 0, err
    assert nfc in out
