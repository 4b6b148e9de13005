"""``cell skills`` end to end on a temporary workspace (CliRunner and real subprocesses)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from console.cli import cell
from engine.store.records import current_file
from skills.aldmp import ALDMP
from skills.dmp import DMP

CELL = Path(sys.executable).with_name("cell")
WORKER = Path(__file__).parents[1] / "engine" / "_store_worker.py"


def _run(home: Path, *args: str, env: dict[str, str] | None = None) -> tuple[int, str, str]:
    result = CliRunner().invoke(cell, ["skills", *args, "--home", str(home)], env=env)
    return result.exit_code, result.stdout, result.stderr


def _motion(scale: float = 1.0, n: int = 150) -> tuple[np.ndarray, np.ndarray]:
    t = np.linspace(0.0, 1.5, n)
    u = t / 1.5
    s = 10 * u**3 - 15 * u**4 + 6 * u**5
    y = np.stack([scale * 0.6 * s, 0.3 * s + 0.05 * np.sin(np.pi * s), -0.4 * scale * s],
                 axis=1)
    return t, y


def _write_csv(path: Path, header: list[str], t: np.ndarray, y: np.ndarray) -> Path:
    lines = [",".join(["t", *header])]
    lines += [",".join(repr(v) for v in [tk, *row]) for tk, row in zip(t.tolist(), y.tolist(),
                                                                      strict=True)]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture
def demo(tmp_path: Path) -> Path:
    t, y = _motion()
    return _write_csv(tmp_path / "demo.csv", ["q1", "q2", "q3"], t, y)


@pytest.fixture
def pose_demo(tmp_path: Path) -> Path:
    t, y = _motion()
    a = 0.4 * y[:, 0]
    poses = np.column_stack([y, np.cos(a / 2), np.zeros_like(a), np.sin(a / 2), np.zeros_like(a)])
    return _write_csv(tmp_path / "pose.csv", ["x", "y", "z", "qw", "qx", "qy", "qz"], t, poses)


def test_fit_show_rollout_match_the_library(tmp_path: Path, demo: Path) -> None:
    home = tmp_path / "ws"
    code, out, err = _run(home, "fit", str(demo), "--name", "approach", "--kind", "aldmp",
                          "--robot", "franka", "--tool", "gripper", "--cell",
                          "rail_position=0.35", "--json")
    assert code == 0, err
    assert json.loads(out)["skill"]["version"] == 1
    code, out, _ = _run(home, "show", "approach", "--json")
    shown = json.loads(out)
    assert shown["schema_version"] == 1
    t, y = _motion()
    assert shown["skill"]["payload"] == ALDMP.fit(t, y).to_dict()
    prov = shown["skill"]["provenance"]
    assert prov["robot"] == "franka" and prov["source"] == "teach"
    assert prov["cell_state"] == {"tool": "gripper", "rail_position": 0.35}
    out_csv = tmp_path / "out.csv"
    code, _, err = _run(home, "rollout", "approach", "--dt", "0.01", "--out", str(out_csv))
    assert code == 0 and "wrote" in err
    data = np.loadtxt(out_csv, delimiter=",", skiprows=1)
    rt, ry = ALDMP.fit(t, y).rollout(0.01)
    np.testing.assert_array_equal(data[:, 0], rt)
    np.testing.assert_array_equal(data[:, 1:], ry)
    assert out_csv.read_text().splitlines()[0] == "t,q1,q2,q3"
    png = tmp_path / "a.png"
    code, _, err = _run(home, "plot", "approach", "--out", str(png))
    assert code == 0, err
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_overwrite_history_restore_rm_trash_undelete(tmp_path: Path, demo: Path) -> None:
    home = tmp_path / "ws"
    assert _run(home, "fit", str(demo), "--name", "a", "--kind", "dmp")[0] == 0
    code, _, err = _run(home, "fit", str(demo), "--name", "a", "--kind", "dmp")
    assert code == 4 and "already exists" in err and "--overwrite" in err
    assert err.startswith("error: ") and err.count("\n") == 1
    assert _run(home, "fit", str(demo), "--name", "a", "--kind", "aldmp", "--overwrite")[0] == 0
    code, out, _ = _run(home, "history", "a", "--json")
    hist = json.loads(out)
    assert [h["version"] for h in hist["history"]] == [1] and hist["current"]["version"] == 2
    assert _run(home, "restore", "a", "1")[0] == 0
    code, out, _ = _run(home, "show", "a", "--json")
    t, y = _motion()
    assert json.loads(out)["skill"]["payload"] == DMP.fit(t, y).to_dict()
    assert json.loads(out)["skill"]["restored_from"] == 1
    assert _run(home, "restore", "a", "7")[0] == 3
    code, _, err = _run(home, "rm", "a")
    assert code == 0 and "undelete" in err
    assert _run(home, "show", "a")[0] == 3
    code, out, _ = _run(home, "trash", "--json")
    assert [e["name"] for e in json.loads(out)["trash"]] == ["a"]
    assert _run(home, "undelete", "a")[0] == 0
    code, out, _ = _run(home, "ls", "--json")
    assert [(e["name"], e["version"]) for e in json.loads(out)["skills"]] == [("a", 3)]
    assert _run(home, "rm", "a")[0] == 0
    assert _run(home, "trash", "--empty", "--yes", "--json")[1].count('"removed": 1') == 1
    assert _run(home, "undelete", "a")[0] == 3


def test_rm_refused_while_a_behaviour_uses_the_skill(tmp_path: Path, demo: Path) -> None:
    home = tmp_path / "ws"
    assert _run(home, "fit", str(demo), "--name", "grasp", "--kind", "ptp")[0] == 0
    (home / "behaviours").mkdir()
    (home / "behaviours" / "assemble.yaml").write_text("states:\n  - skill: grasp\n")
    code, out, _ = _run(home, "where-used", "grasp")
    assert code == 0 and "assemble.yaml:2:" in out
    code, _, err = _run(home, "rm", "grasp")
    assert code == 4 and err == ("error: skill 'grasp' is used by 1 behaviour reference: "
                                 "assemble.yaml:2; pass --force to move it to the trash "
                                 "anyway\n")          # the line the console's refusal shows
    code, _, err = _run(home, "mv", "grasp", "grasp_v2")
    assert code == 4 and "assemble.yaml:2; pass --force to rename it anyway" in err
    assert _run(home, "show", "grasp")[0] == 0                  # refused: still there
    code, out, _ = _run(home, "mv", "grasp", "grasp_v2", "--force", "--json")
    assert code == 0 and json.loads(out)["renamed_from"] == "grasp"
    assert _run(home, "mv", "grasp_v2", "grasp")[0] == 0      # not used under the new name
    assert _run(home, "rm", "grasp", "--force")[0] == 0


def test_pauses_remove_by_default_refuse_and_split_say_what_to_do(tmp_path: Path) -> None:
    home = tmp_path / "ws"
    t = np.arange(0.0, 2.0, 0.01)           # two moves, at rest from 0.6 s to 1.0 s and after 1.6 s
    u1, u2 = np.clip(t / 0.6, 0, 1), np.clip((t - 1.0) / 0.6, 0, 1)
    s = 0.5 * (10 * u1**3 - 15 * u1**4 + 6 * u1**5) + 0.5 * (10 * u2**3 - 15 * u2**4 + 6 * u2**5)
    paused = _write_csv(tmp_path / "paused.csv", ["q1", "q2"], t, np.c_[s, 0.5 * s])
    code, _, err = _run(home, "fit", str(paused), "--name", "reach", "--pauses", "refuse")
    assert code == 2 and err.count("\n") == 1
    assert "paused.csv stops at t = 0.58 s to 1.02 s" in err and "--pauses remove" in err
    code, _, err = _run(home, "fit", str(paused), "--name", "reach", "--pauses", "split")
    assert code == 2 and err.count("\n") == 1
    assert "splits into the regular segments 0-0.58 s, 1.02-1.99 s" in err
    assert "--pauses remove" in err
    # the command the refusals suggest works, and it is the default
    code, out, err = _run(home, "fit", str(paused), "--name", "reach", "--pauses", "remove",
                          "--json")
    assert code == 0, err
    doc = json.loads(out)
    assert doc["skill"]["kind"] == "aldmp" and 0.7 < doc["standstill_seconds"] < 1.0
    code, out, _ = _run(home, "show", "reach", "--json")
    assert json.loads(out)["skill"]["payload"]["duration"] == pytest.approx(
        2.0 - 0.01 - doc["standstill_seconds"])
    code, out, err = _run(home, "fit", str(paused), "--name", "again", "--json")
    assert code == 0 and json.loads(out)["standstill_seconds"] == doc["standstill_seconds"]
    assert _run(home, "fit", str(paused), "--name", "x", "--pauses", "sometimes")[0] == 2


def test_fit_help_explains_the_pause_options(tmp_path: Path) -> None:
    code, out, _ = _run(tmp_path / "ws", "fit", "--help")
    assert code == 0
    text = " ".join(out.split())
    assert "--pauses [remove|refuse|split]" in text and "default: remove" in text
    assert "cut the standstills out of the timing" in text and "3.3.1" in text


def test_cartesian_and_ptp_fits(tmp_path: Path, demo: Path, pose_demo: Path) -> None:
    home = tmp_path / "ws"
    assert _run(home, "fit", str(pose_demo), "--name", "c", "--kind", "cartesian_dmp")[0] == 0
    code, out, _ = _run(home, "rollout", "c", "--dt", "0.05")
    assert code == 0 and out.splitlines()[0] == "t,x,y,z,qw,qx,qy,qz"
    assert _run(home, "fit", str(pose_demo), "--name", "p", "--kind", "ptp")[0] == 0
    code, out, _ = _run(home, "show", "p", "--json")
    payload = json.loads(out)["skill"]["payload"]
    assert payload["space"] == "cartesian" and payload["profile"] == "minimum_jerk"
    assert _run(home, "rollout", "p", "--dt", "0.1")[0] == 0
    assert _run(home, "fit", str(demo), "--name", "j", "--kind", "ptp", "--v-max", "1",
                "--a-max", "2")[0] == 0
    code, out, _ = _run(home, "rollout", "j", "--dt", "0.01", "--json")
    traj = json.loads(out)
    np.testing.assert_allclose(traj["y"][-1], _motion()[1][-1])
    assert _run(home, "fit", str(pose_demo), "--name", "x", "--kind", "aldmp")[0] == 2
    assert _run(home, "fit", str(demo), "--name", "x", "--kind", "cartesian_dmp")[0] == 2
    assert _run(home, "rollout", "nope")[0] == 3


def test_learn_and_generalize(tmp_path: Path) -> None:
    home = tmp_path / "ws"
    demos = []
    for i, scale in enumerate([0.8, 1.0, 1.2, 1.4]):
        t, y = _motion(scale)
        demos.append(str(_write_csv(tmp_path / f"d{i}.csv", ["q1", "q2", "q3"], t, y)))
    queries = tmp_path / "q.csv"
    queries.write_text("height\n-0.8\n-0.4\n0.0\n0.4\n")
    code, _, err = _run(home, "learn", "reach", *demos, "--queries", str(queries))
    assert code == 0, err
    code, out, err = _run(home, "generalize", "reach", "--query", "-0.2", "--json")
    assert code == 0, err
    assert json.loads(out)["skill"]["kind"] == "aldmp"
    code, out, err = _run(home, "generalize", "reach", "--query", "-0.2", "--as", "reach_mid",
                          "--json")
    assert code == 0, err
    code, out, _ = _run(home, "show", "reach_mid", "--json")
    prov = json.loads(out)["skill"]["provenance"]
    assert prov["source"] == "learned" and prov["origin"]["query"] == [-0.2]
    assert _run(home, "generalize", "reach", "--query", "5.0")[0] == 2   # outside the region
    assert _run(home, "rollout", "reach")[0] == 2
    code, _, err = _run(home, "learn", "bad", *demos[:2], "--queries", str(queries))
    assert code == 2 and "query rows" in err


def test_export_import(tmp_path: Path, demo: Path) -> None:
    home, other = tmp_path / "ws", tmp_path / "ws2"
    assert _run(home, "fit", str(demo), "--name", "a", "--kind", "aldmp")[0] == 0
    assert _run(home, "fit", str(demo), "--name", "b", "--kind", "dmp")[0] == 0
    ex = tmp_path / "ex.json"
    assert _run(home, "export", "a", "b", "--out", str(ex))[0] == 0
    code, out, err = _run(other, "import", str(ex), "--json")
    assert code == 0, err
    code, out, _ = _run(other, "show", "a", "--json")
    skill = json.loads(out)["skill"]
    assert skill["provenance"]["source"] == "import"
    assert skill["provenance"]["origin"]["source"] == "teach"
    code, orig, _ = _run(home, "show", "a", "--json")
    assert skill["payload"] == json.loads(orig)["skill"]["payload"]
    assert _run(other, "plot", "a", "--out", str(tmp_path / "p.png"))[0] == 0
    code, _, err = _run(other, "import", str(ex))
    assert code == 4
    assert _run(other, "import", str(ex), "--overwrite")[0] == 0
    (tmp_path / "junk.json").write_text('{"format": "other"}')
    assert _run(other, "import", str(tmp_path / "junk.json"))[0] == 2
    doc = json.loads(ex.read_text())
    doc["skills"][0]["name"] = "fresh"
    doc["skills"][1]["version"] = "x"
    (tmp_path / "bad1.json").write_text(json.dumps(doc))
    assert _run(other, "import", str(tmp_path / "bad1.json"))[0] == 2
    doc["skills"][1]["version"] = 1
    doc["skills"][1]["payload"]["weights"][0][0] = float("nan")
    (tmp_path / "bad2.json").write_text(json.dumps(doc))       # json writes NaN
    code, _, err = _run(other, "import", str(tmp_path / "bad2.json"))
    assert code == 2 and "nan" in err
    assert "fresh" not in _run(other, "ls", "--json")[1]        # all or nothing


def test_bad_input_exit_codes_and_json_errors(tmp_path: Path) -> None:
    home = tmp_path / "ws"
    bad = tmp_path / "bad.csv"
    bad.write_text("t,q1\n0,0\n0.1,abc\n")
    code, _, err = _run(home, "fit", str(bad), "--name", "x")
    assert code == 2 and "bad.csv:3" in err
    bad.write_text("time,a\n0,0\n")
    assert _run(home, "fit", str(bad), "--name", "x")[0] == 2
    assert _run(home, "fit", str(tmp_path / "missing.csv"), "--name", "x")[0] == 2
    t, y = _motion()
    good = _write_csv(tmp_path / "g.csv", ["q1", "q2", "q3"], t, y)
    code, _, err = _run(home, "fit", str(good), "--name", "a/b", "--json")
    assert code == 2
    assert json.loads(err) == {"error": json.loads(err)["error"], "kind": "bad_input",
                               "exit_code": 2}
    assert "path separator" in json.loads(err)["error"]
    code, _, err = _run(home, "show", "nothing", "--json")
    assert code == 3 and json.loads(err)["kind"] == "not_found"
    assert _run(home, "ls", "--bogus")[0] == 2


def test_damaged_store_and_recover(tmp_path: Path, demo: Path) -> None:
    home = tmp_path / "ws"
    assert _run(home, "fit", str(demo), "--name", "a", "--kind", "dmp")[0] == 0
    assert _run(home, "fit", str(demo), "--name", "b", "--kind", "dmp")[0] == 0
    assert _run(home, "fit", str(demo), "--name", "a", "--kind", "aldmp", "--overwrite")[0] == 0
    index = home / "store" / f"{current_file('skills', 'a')}.json"
    index.write_bytes(index.read_bytes()[:100])
    code, _, err = _run(home, "ls")
    assert code == 1 and str(index) in err and "store recover" in err
    assert _run(home, "store", "check")[0] == 1
    code, _, err = _run(home, "store", "recover")
    assert code == 0 and "rebuilt 1 damaged file" in err and "nothing lost" in err
    code, out, _ = _run(home, "ls", "--json")     # the newest write (a version 2) is kept
    assert [(s["name"], s["version"], s["kind"]) for s in json.loads(out)["skills"]] == [
        ("a", 2, "aldmp"), ("b", 1, "dmp")]


def test_busy_store_exit_5(tmp_path: Path, demo: Path) -> None:
    home = tmp_path / "ws"
    assert _run(home, "fit", str(demo), "--name", "a", "--kind", "ptp")[0] == 0
    holder = subprocess.Popen([sys.executable, str(WORKER), "hold", str(home / "store"), "20"],
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "locked"
        code, _, err = _run(home, "rm", "a", env={"CELL_LOCK_TIMEOUT": "0.2"})
        assert code == 5 and "busy" in err
    finally:
        holder.kill()
        holder.wait()


def test_real_cell_subprocesses(tmp_path: Path, demo: Path) -> None:
    env = {**os.environ, "CELL_HOME": str(tmp_path / "home")}
    fit = subprocess.run([str(CELL), "skills", "fit", str(demo), "--name", "a", "--kind",
                          "dmp", "--json"], env=env, capture_output=True, text=True, check=False)
    assert fit.returncode == 0, fit.stderr
    assert (tmp_path / "home" / "store" / f"{current_file('skills', 'a')}.json").exists()
    ls = subprocess.run([str(CELL), "skills", "ls", "--json"], env=env, capture_output=True,
                        text=True, check=False)
    assert ls.returncode == 0 and json.loads(ls.stdout)["skills"][0]["name"] == "a"
    missing = subprocess.run([str(CELL), "skills", "show", "zz", "--json"], env=env,
                             capture_output=True, text=True, check=False)
    assert missing.returncode == 3 and missing.stdout == ""
    assert json.loads(missing.stderr)["exit_code"] == 3
    usage = subprocess.run([str(CELL), "skills", "show", "--json"], env=env,
                           capture_output=True, text=True, check=False)
    assert usage.returncode == 2 and json.loads(usage.stderr)["kind"] == "bad_input"
