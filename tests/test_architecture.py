"""Enforce the dependency rules of the house style (shared STYLE.md, "Layout and dependency
direction") by walking every module's imports with :mod:`ast`."""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("skills", "engine", "sim", "console")
#: Third-party top-level modules `skills` may use; everything else must be stdlib.
SKILLS_THIRD_PARTY = {"numpy", "scipy", "sklearn"}
#: Modules of `engine` that `sim` may import (it implements the engine's ports).
ENGINE_FOR_SIM = {"engine", "engine.ports", "engine.events", "engine.errors",
                  "engine.capabilities"}
#: Third-party modules the engine must never see.
ENGINE_FORBIDDEN = {"textual", "rich", "pybullet", "pinocchio", "pybullet_data"}
SIM_ONLY = {"pybullet", "pybullet_data", "pinocchio"}


def _modules() -> list[tuple[str, Path]]:
    out = []
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            rel = path.relative_to(ROOT).with_suffix("")
            parts = list(rel.parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out.append((".".join(parts), path))
    return out


def _imports(module: str, path: Path) -> set[str]:
    """Absolute names of everything ``module`` imports (relative imports resolved)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    is_pkg = path.name == "__init__.py"
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split(".")
                if not is_pkg:
                    base = base[:-1]
                base = base[: len(base) - (node.level - 1)]
                prefix = ".".join(base)
                target = f"{prefix}.{node.module}" if node.module else prefix
            else:
                target = node.module or ""
            names.add(target)
            names.update(f"{target}.{alias.name}" for alias in node.names)
    return names


MODULES = _modules()


def _top(name: str) -> str:
    return name.split(".")[0]


def test_packages_exist() -> None:
    assert {m.split(".")[0] for m, _ in MODULES} == set(PACKAGES)


@pytest.mark.parametrize(("module", "path"), MODULES, ids=[m for m, _ in MODULES])
def test_dependency_rules(module: str, path: Path) -> None:
    pkg = _top(module)
    imported = _imports(module, path)
    tops = {_top(n) for n in imported}
    problems: list[str] = []
    if pkg != "console" and "console" in tops:
        problems.append("nothing may import console")
    if pkg == "skills":
        ours = tops & {"engine", "sim", "console"}
        if ours:
            problems.append(f"skills imports {sorted(ours)}")
        foreign = {t for t in tops if t not in sys.stdlib_module_names
                   and t not in SKILLS_THIRD_PARTY and t != "skills"}
        if foreign:
            problems.append(f"skills imports third-party {sorted(foreign)}")
    if pkg == "engine":
        bad = tops & ({"sim", "console"} | ENGINE_FORBIDDEN)
        if bad:
            problems.append(f"engine imports {sorted(bad)}")
    if pkg != "sim" and tops & SIM_ONLY:
        problems.append(f"{sorted(tops & SIM_ONLY)} may only be imported inside sim/")
    if pkg == "sim":
        engine_mods = {n for n in imported if _top(n) == "engine"}
        # `from engine.ports import X` yields both 'engine.ports' and 'engine.ports.X'.
        allowed_parents = ENGINE_FOR_SIM - {"engine"}
        bad = {n for n in engine_mods
               if n not in ENGINE_FOR_SIM and n.rsplit(".", 1)[0] not in allowed_parents}
        if bad:
            problems.append(f"sim may import only engine.ports/events/errors/capabilities, got "
                            f"{sorted(bad)}")
    if pkg == "console" and "sim" in tops and not module.startswith("console.composition"):
        problems.append("console imports sim outside its composition root (console/composition*)")
    assert not problems, f"{path.relative_to(ROOT)}: " + "; ".join(problems)


def test_rules_catch_a_violation(tmp_path: Path) -> None:
    """The walker itself works: a relative import that climbs into another package is seen."""
    pkg = tmp_path / "skills"
    pkg.mkdir()
    mod = pkg / "bad.py"
    mod.write_text("from engine.store import SkillStore\nfrom . import basis\n")
    names = _imports("skills.bad", mod)
    assert "engine.store" in names and "skills.basis" in names
