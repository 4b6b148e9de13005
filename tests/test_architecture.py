"""Enforce the dependency rules of the house style (shared STYLE.md, "Layout and dependency
direction") by walking every module's imports with :mod:`ast`.

The rules are an allow-list: a top-level package may import only the packages (and, for
``engine``, the modules) named here, and nobody imports another top-level package's private
names (``_x``) or private modules (``a._b``).

=========  ============================================================================
package    may import (besides the standard library and itself)
=========  ============================================================================
skills     numpy, scipy, scikit-learn -- nothing else, none of ours
engine     skills; third-party libraries, but no UI (textual, rich, click) and no physics
sim        skills; of engine only the modules in :data:`ENGINE_FOR_SIM`; physics libraries
console    engine, skills; sim only inside the composition root ``console.composition``
=========  ============================================================================
"""

from __future__ import annotations

import ast
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("skills", "engine", "sim", "console")
#: Our packages each top-level package may import (rules below narrow some of them).
ALLOWED: dict[str, frozenset[str]] = {
    "skills": frozenset(),
    "engine": frozenset({"skills"}),
    "sim": frozenset({"skills", "engine"}),
    "console": frozenset({"skills", "engine", "sim"}),
}
#: Third-party top-level modules `skills` may use; everything else must be stdlib.
SKILLS_THIRD_PARTY = frozenset({"numpy", "scipy", "sklearn"})
#: Modules of `engine` that `sim` may import: it implements the engine's ports and optional
#: capabilities, raises its errors and emits its events -- nothing else of the engine.
ENGINE_FOR_SIM = frozenset({"engine.ports", "engine.events", "engine.errors",
                            "engine.capabilities",
                            # the interlock policy both cells call (the `sim` part of issue 12)
                            "engine.interlocks",
                            # what an arm accepts as a trajectory command, checked once
                            "engine.trajectories"})
#: The only package of `console` that may import `sim`.
COMPOSITION_ROOT = "console.composition"
#: Third-party modules only `sim` may import (physics), and only `console` (user interface).
SIM_ONLY = frozenset({"pybullet", "pybullet_data", "pinocchio"})
CONSOLE_ONLY = frozenset({"textual", "textual_plotext", "rich", "click"})

#: Modules that break a rule today and whose fix is another part of issue 12, with that part.
#: Each is a strict xfail: once fixed the test passes, fails as XPASS, and the entry must go.
KNOWN_VIOLATIONS: dict[str, str] = {}


@dataclass(frozen=True)
class Imported:
    """One imported name: ``module`` (absolute, resolved) and, for ``from m import x`` where
    ``x`` is not a module, the attribute ``name``."""

    module: str
    name: str = ""
    line: int = 0

    @property
    def top(self) -> str:
        return self.module.split(".")[0]

    @property
    def private(self) -> str:
        """The first private part (``_x``, not a dunder) of the module path or the name."""
        parts = self.module.split(".") + ([self.name] if self.name else [])
        for part in parts:
            if part.startswith("_") and not (part.startswith("__") and part.endswith("__")):
                return part
        return ""

    def __str__(self) -> str:
        return f"{self.module}.{self.name}" if self.name else self.module


def module_name(path: Path, root: Path = ROOT) -> str:
    """Dotted name of the module at ``path`` (a package is named by its folder)."""
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _modules() -> list[tuple[str, Path]]:
    return [(module_name(path), path) for pkg in PACKAGES
            for path in sorted((ROOT / pkg).rglob("*.py"))]


MODULES = _modules()
KNOWN_MODULES = frozenset(m for m, _ in MODULES)


def imports(module: str, source: str, *, is_package: bool = False,
            known: frozenset[str] = KNOWN_MODULES) -> list[Imported]:
    """Everything ``module`` imports (relative imports resolved; ``from p import m`` of a
    module ``p.m`` in ``known`` is the module ``p.m``)."""
    out: list[Imported] = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out += [Imported(alias.name, line=node.lineno) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split(".")
                if not is_package:
                    base = base[:-1]
                base = base[: len(base) - (node.level - 1)]
                target = ".".join([*base, *([node.module] if node.module else [])])
            else:
                target = node.module or ""
            for alias in node.names:
                sub = f"{target}.{alias.name}" if target else alias.name
                if sub in known or not target:
                    out.append(Imported(sub, line=node.lineno))
                else:
                    out.append(Imported(target, alias.name, line=node.lineno))
    return out


def problems(module: str, imported: list[Imported]) -> list[tuple[str, str]]:
    """``(rule, message)`` for every rule ``module``'s imports break."""
    pkg = module.split(".")[0]
    found: list[tuple[str, str]] = []
    for imp in imported:
        top = imp.top
        where = f"line {imp.line}: {imp}"
        if top in PACKAGES and top != pkg:
            if top not in ALLOWED[pkg]:
                rule = "nothing imports console" if top == "console" else "our packages"
                found.append((rule, f"{where}: {pkg} may import only "
                                    f"{sorted(ALLOWED[pkg]) or 'none of ours'}"))
            elif pkg == "sim" and top == "engine" and imp.module not in ENGINE_FOR_SIM:
                found.append(("sim sees only engine's ports", f"{where}: sim may import only "
                              f"{sorted(ENGINE_FOR_SIM)} of engine"))
            elif (pkg == "console" and top == "sim" and module != COMPOSITION_ROOT
                  and not module.startswith(COMPOSITION_ROOT + ".")):
                found.append(("sim only in the composition root",
                              f"{where}: console imports sim only in {COMPOSITION_ROOT}"))
            if imp.private:
                found.append(("no private names across packages",
                              f"{where}: {imp.private!r} is private to {top}"))
        elif top not in PACKAGES and top not in sys.stdlib_module_names:
            if pkg == "skills" and top not in SKILLS_THIRD_PARTY:
                found.append(("skills third-party", f"{where}: skills may use only "
                              f"{sorted(SKILLS_THIRD_PARTY)}"))
            if top in SIM_ONLY and pkg != "sim":
                found.append(("physics only in sim", f"{where}: only sim may import {top}"))
            if top in CONSOLE_ONLY and pkg != "console":
                found.append(("user interface only in console",
                              f"{where}: only console may import {top}"))
    return found


def _params() -> list[object]:
    out: list[object] = []
    for module, path in MODULES:
        marks = ([pytest.mark.xfail(reason=KNOWN_VIOLATIONS[module], strict=True)]
                 if module in KNOWN_VIOLATIONS else [])
        out.append(pytest.param(module, path, id=module, marks=marks))
    return out


def test_packages_exist() -> None:
    assert {m.split(".")[0] for m, _ in MODULES} == set(PACKAGES)


@pytest.mark.parametrize(("module", "path"), _params())
def test_dependency_rules(module: str, path: Path) -> None:
    found = problems(module, imports(module, path.read_text(encoding="utf-8"),
                                     is_package=path.name == "__init__.py"))
    assert not found, f"{path.relative_to(ROOT)}: " + "; ".join(
        f"[{rule}] {msg}" for rule, msg in found)


def test_known_violations_name_existing_modules() -> None:
    """An entry whose module was moved or deleted is stale: delete it."""
    assert set(KNOWN_VIOLATIONS) <= KNOWN_MODULES, sorted(set(KNOWN_VIOLATIONS) - KNOWN_MODULES)


# ----------------------------------------------------------------------- the walker itself
def _rules(module: str, source: str, *, is_package: bool = False,
           known: frozenset[str] = KNOWN_MODULES) -> set[str]:
    return {rule for rule, _ in problems(module, imports(module, source, is_package=is_package,
                                                         known=known))}


@pytest.mark.parametrize(("module", "source", "rule"), [
    ("engine.store.db", "from console.cli import main\n", "nothing imports console"),
    ("sim.cell.x", "import console\n", "nothing imports console"),
    ("skills.dmp", "from engine.store import SkillStore\n", "our packages"),
    ("skills.dmp", "from . import basis\nfrom .. import engine\n", "our packages"),
    ("engine.programs.x", "from sim.cell import make_sim_cell\n", "our packages"),
    ("engine.programs.x", "from ...sim import cell\n", "our packages"),
    ("sim.cell.x", "from engine.store import SkillStore\n", "sim sees only engine's ports"),
    ("sim.cell.x", "import engine.parallel\n", "sim sees only engine's ports"),
    ("sim.cell.x", "from engine import programs\n", "sim sees only engine's ports"),
    ("console.commands.x", "from sim.layout.problem import load_problem\n",
     "sim only in the composition root"),
    ("console.compositionx", "import sim.cell\n", "sim only in the composition root"),
    ("console.composition.x", "from sim.layout.optimise import _CONVERGED\n",
     "no private names across packages"),
    ("console.commands.x", "from engine.behaviours._parser import parse\n",
     "no private names across packages"),
    ("console.commands.x", "import engine.behaviours._parser\n",
     "no private names across packages"),
    ("sim.cell.x", "from engine.errors import _message\n", "no private names across packages"),
    ("skills.dmp", "import pandas\n", "skills third-party"),
    ("engine.x", "import pybullet as p\n", "physics only in sim"),
    ("console.composition.x", "from pinocchio import SE3\n", "physics only in sim"),
    ("engine.x", "from textual.app import App\n", "user interface only in console"),
    ("sim.x", "import rich\n", "user interface only in console"),
])
def test_walker_catches_each_rule(module: str, source: str, rule: str) -> None:
    assert rule in _rules(module, source), (module, source)


@pytest.mark.parametrize(("module", "source"), [
    ("console.composition.sim", "from sim.cell.plots import plot_torques\n"),
    ("console.composition", "from sim.cell import SimCell\n"),
    ("sim.cell.cell", "from engine.capabilities import MotionTelemetry\n"
                      "from engine.ports import Cell\nfrom engine import errors\n"),
    ("engine.behaviours.executor", "from ._parser import parse\nfrom . import _parser\n"),
    ("console.tui.app", "from __future__ import annotations\nfrom engine.ports import Cell\n"
                        "from skills import ALDMP\nimport numpy\n"),
    ("skills.dmp", "import numpy as np\nfrom scipy import linalg\nfrom . import _basis\n"),
])
def test_walker_lets_allowed_imports_pass(module: str, source: str) -> None:
    known = KNOWN_MODULES | {"engine.errors"}
    assert _rules(module, source, known=known) == set(), (module, source)


def test_relative_imports_resolve_to_absolute_modules() -> None:
    known = frozenset({"skills.basis", "engine.store", "engine.behaviours._parser"})
    got = imports("skills.bad", "from engine.store import SkillStore\nfrom . import basis\n",
                  known=known)
    assert [str(i) for i in got] == ["engine.store.SkillStore", "skills.basis"]
    pkg = imports("engine.behaviours", "from ._parser import parse\n", is_package=True,
                  known=known)
    assert pkg == [Imported("engine.behaviours._parser", "parse", 1)]
