"""``file`` parameters: relative paths are taken from the behaviour file's folder, by the
validator and the executor alike (:func:`engine.behaviours.values.resolve_file_param`), so a
behaviours folder can be moved or copied with its files; absolute paths keep working; a missing
file is refused at validation time."""

from __future__ import annotations

import shutil
import textwrap
from pathlib import Path
from typing import Any, ClassVar

import pytest

from engine.behaviours.examples import install_examples
from engine.behaviours.executor import Executor, RunOptions
from engine.behaviours.format import load_tree
from engine.behaviours.journal import StoreSkills, read_journal
from engine.behaviours.schema import BehaviourError
from engine.behaviours.state import ArgSpec, Context, State
from engine.behaviours.validate import check
from engine.behaviours.values import resolve_file_param, resolve_file_params
from engine.fake import FakeCell, default_fake_cell
from engine.store import SkillStore


class ReadText(State):
    """Reads the file named by argument ``path`` and journals its text (``read_text``)."""

    ARGS: ClassVar[dict[str, ArgSpec]] = {"path": ArgSpec("text")}

    def update(self, ctx: Context) -> str | None:
        ctx.journal.record("read_text", text=Path(self.args["path"]).read_text())
        return "done"


REGISTRY: dict[str, type[State]] = {"read_text": ReadText}


def _write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


READER = """\
    parameters:
      data: {type: file, default: data.txt}
    userdata: {seen: []}
    outcomes: [finished, failed]
    states:
      read: {type: read_text, args: {path: $param.data}, transitions: {done: finished,
             failed: failed}}
    """


def _run_reader(path: Path, tmp_path: Path, **params: Any) -> tuple[str, list[str]]:
    tree = load_tree(path)
    store = SkillStore(tmp_path / "store")
    res = Executor(tree, cell=default_fake_cell(), store=store, registry=REGISTRY,
                   options=RunOptions(autonomy="full", params=params)).run()
    return res.status, _seen(store, res.run)


def _seen(store: SkillStore, run: str) -> list[str]:
    """Texts the run's ``read_text`` states read, in order."""
    return [e["text"] for e in read_journal(store.db, run) if e["kind"] == "read_text"]


def test_resolve_file_param_relative_absolute_and_home(tmp_path: Path) -> None:
    b = tmp_path / "behaviours" / "b.yaml"
    assert resolve_file_param("p.json", b) == tmp_path / "behaviours" / "p.json"
    assert resolve_file_param("sub/p.json", b) == tmp_path / "behaviours" / "sub" / "p.json"
    assert resolve_file_param(tmp_path / "x.json", b) == tmp_path / "x.json"
    assert resolve_file_param("~/x.json", b) == Path.home() / "x.json"
    assert resolve_file_param("p.json", Path("rel") / "b.yaml").is_absolute()


def test_resolve_file_params_only_touches_file_parameters(tmp_path: Path) -> None:
    text = READER.replace("parameters:\n", "parameters:\n      note: {type: text, default: a}\n")
    b = load_tree(_write(tmp_path / "b.yaml", text))
    once = resolve_file_params(b, {"data": "d.txt", "note": "n.txt", "other": "o"})
    assert once == {"data": str(tmp_path / "d.txt"), "note": "n.txt", "other": "o"}
    assert resolve_file_params(b, once) == once                     # idempotent
    assert resolve_file_params(b, {"data": ""}) == {"data": ""}


def test_copied_reader_still_validates_and_runs(tmp_path: Path,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    src = _write(tmp_path / "a" / "behaviours" / "reader.yaml", READER)
    _write(src.parent / "data.txt", "from a")
    dst = tmp_path / "b" / "behaviours"
    shutil.copytree(src.parent, dst)
    _write(dst / "data.txt", "from b")
    shutil.rmtree(tmp_path / "a")
    monkeypatch.chdir(tmp_path)                   # not the behaviour folder: cwd must not matter
    assert check(load_tree(dst / "reader.yaml"), registry=REGISTRY) == []
    assert _run_reader(dst / "reader.yaml", tmp_path) == ("finished", ["from b"])


def test_param_relative_to_the_behaviour_file_and_absolute(tmp_path: Path,
                                                           monkeypatch: pytest.MonkeyPatch
                                                           ) -> None:
    path = _write(tmp_path / "behaviours" / "reader.yaml", READER)
    _write(path.parent / "more" / "other.txt", "relative")
    elsewhere = _write(tmp_path / "elsewhere" / "abs.txt", "absolute")
    monkeypatch.chdir(tmp_path / "elsewhere")
    b = load_tree(path)
    assert check(b, registry=REGISTRY, params={"data": "more/other.txt"}) == []
    assert check(b, registry=REGISTRY, params={"data": str(elsewhere)}) == []
    assert _run_reader(path, tmp_path, data="more/other.txt") == ("finished", ["relative"])
    assert _run_reader(path, tmp_path, data=str(elsewhere)) == ("finished", ["absolute"])


def test_missing_file_is_refused_at_validation(tmp_path: Path) -> None:
    path = _write(tmp_path / "behaviours" / "reader.yaml", READER)
    b = load_tree(path)
    expected = tmp_path / "behaviours" / "nope.txt"
    problems = [str(p) for p in check(b, registry=REGISTRY, params={"data": "nope.txt"})]
    assert len(problems) == 1, problems
    assert "reader.yaml:2: " in problems[0] and "'data'" in problems[0]
    assert str(expected) in problems[0] and "does not exist" in problems[0]
    (tmp_path / "behaviours" / "data.txt").mkdir()
    problems = [str(p) for p in check(b, registry=REGISTRY)]
    assert any("is a folder" in p and str(tmp_path / "behaviours" / "data.txt") in p
               for p in problems), problems
    cell = default_fake_cell()
    store = SkillStore(tmp_path / "store")
    with pytest.raises(BehaviourError, match="does not exist"):
        Executor(b, cell=cell, store=store, registry=REGISTRY,
                 options=RunOptions(params={"data": "nope.txt"})).run()


def test_sub_behaviour_defaults_and_literal_args_use_their_own_files(tmp_path: Path) -> None:
    """A sub-behaviour's default is taken from the sub's folder; a literal argument written in
    the including file from the including file's folder; a ``$param`` value passes as resolved."""
    subs = tmp_path / "lib"
    _write(subs / "reader.yaml", READER)
    _write(subs / "data.txt", "sub default")
    top = _write(tmp_path / "top" / "top.yaml", """\
        parameters:
          mine: {type: file, default: mine.txt}
        userdata: {seen: []}
        outcomes: [finished, failed]
        states:
          a: {type: behaviour, behaviour: reader, transitions: {finished: b, failed: failed}}
          b: {type: behaviour, behaviour: reader, args: {data: local.txt},
              transitions: {finished: c, failed: failed}}
          c: {type: behaviour, behaviour: reader, args: {data: $param.mine},
              transitions: {finished: finished, failed: failed}}
        """)
    _write(top.parent / "local.txt", "top literal")
    _write(top.parent / "mine.txt", "top param")
    tree = load_tree(top, subs)
    assert check(tree, registry=REGISTRY) == []
    store = SkillStore(tmp_path / "store")
    res = Executor(tree, cell=default_fake_cell(), store=store, registry=REGISTRY,
                   options=RunOptions(autonomy="full")).run()
    assert res.status == "finished"
    assert _seen(store, res.run) == ["sub default", "top literal", "top param"]
    (top.parent / "local.txt").unlink()
    problems = [str(p) for p in check(tree, registry=REGISTRY)]
    assert len(problems) == 1 and "top.yaml:7: " in problems[0], problems
    assert str(top.parent / "local.txt") in problems[0]


@pytest.fixture(scope="module")
def copied_examples(tmp_path_factory: pytest.TempPathFactory
                    ) -> tuple[Path, SkillStore, FakeCell]:
    """The example workspace installed in one folder, its behaviours copied to another and the
    original folder removed."""
    root = tmp_path_factory.mktemp("ws")
    cell = default_fake_cell()
    store = SkillStore(root / "store")
    install_examples(root / "first", store, cell)
    moved = root / "second" / "behaviours"
    shutil.copytree(root / "first" / "behaviours", moved)
    shutil.rmtree(root / "first")
    return moved, store, cell


def test_installed_examples_name_no_absolute_path(copied_examples: tuple) -> None:
    folder, _, _ = copied_examples
    for path in folder.glob("*.yaml"):
        assert str(folder.parents[1]) not in path.read_text()


def test_copied_examples_validate_and_run_on_the_fake_cell(copied_examples: tuple) -> None:
    folder, store, cell = copied_examples
    tree = load_tree(folder / "headlight_x82.yaml", folder)
    assert check(tree, skills=StoreSkills(store), cell=cell) == []
    res = Executor(tree, cell=cell, store=store,
                   options=RunOptions(autonomy="full", tick=0.05)).run()
    assert (res.status, res.outcome) == ("finished", "finished"), res.error
    started = read_journal(store.db, res.run)[0]
    assert started["kind"] == "run_started"
