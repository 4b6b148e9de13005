"""The example workspace written by ``cell init`` (issue 6, item 8).

Behaviour files shipped as package data (read with :mod:`importlib.resources`):

========================  ===============================================================
file                      what it does
========================  ===============================================================
``headlight_x07``         thesis 4.1.3, Fig. 4.2b: hexapods to the X07 layout, insert the
                          LWR drive, heat shield and bulb holder, fasten the screw; KPIs
                          of Table 4.3 (heat-shield and screw height with LSL/USL, OK/NOK)
``headlight_x82``         Fig. 4.2a: hexapods to the X82 layout, insert the LWR drive
``reposition_rail``       push the robot along its rail to another station and back
``rail_taught_stations``  the same with rail programs taught by guidance (thesis 3.2),
                          used by name: ``rail_to_station_b``, ``rail_to_station_a``
``screw_round_part``      Fig. 2.6b: screw three sides of a round part, turning the rotary
                          table between them (includes ``screw_side`` three times)
========================  ===============================================================

X07 and X82 differ only in the hexapod layout (the first state) and the parts: switching
between them is a hexapod reconfiguration (thesis 4.1.2), planned by the cell when the state
starts, from the measured top plates to the workpiece's layout of the installed (accepted)
layout — no stored path, so a layout change or an interrupted carry needs no re-planning.
:func:`install_examples` copies the files into ``<workspace>/behaviours/`` as they are and
teaches the skills they use into the store from scripted demonstrations on the given cell
(:func:`teach_example_skills`), and the reconfiguration programs by scripted guidance
(:func:`teach_example_programs`).
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from ...ports import Cell
from ...store import SkillStore
from ...workspace import Workspace
from .plans import synthetic_plans
from .teach import ExampleGeometry, example_poses, teach_example_skills
from .teach_programs import EXAMPLE_PROGRAMS, teach_example_programs

#: Example behaviours, in the order ``cell init`` lists them.
EXAMPLES: tuple[str, ...] = ("headlight_x07", "headlight_x82", "reposition_rail",
                             "rail_taught_stations", "screw_round_part", "screw_side")


def example_text(name: str) -> str:
    """The YAML text of example ``name`` (one of :data:`EXAMPLES`)."""
    if name not in EXAMPLES:
        raise KeyError(f"no example behaviour {name!r}; examples: {list(EXAMPLES)}")
    return resources.files(__name__).joinpath(f"{name}.yaml").read_text(encoding="utf-8")


def install_examples(workspace: Workspace | str | Path, store: SkillStore, cell: Cell, *,
                     overwrite: bool = False, teach: bool = True) -> dict[str, list[str]]:
    """Write the example behaviours into the workspace and teach their skills.

    Parameters
    ----------
    workspace : Workspace or path
        The workspace (its ``behaviours/`` folder is created).
    store : SkillStore
        The workspace's skill store.
    cell : Cell
        The cell to teach on (the simulation for ``cell init``; the fake cell in tests). Its
        hexapods must be in the X07 layout, the arm free, at its start configuration.
    overwrite : bool
        Replace behaviour files and skills that already exist (default: keep them,
        so an operator's edits and re-taught skills survive a second ``cell init``).
    teach : bool
        Teach the skills (False: files only).

    Returns
    -------
    dict
        ``{"behaviours": [written paths], "skills": [taught names]}``.
    """
    root = workspace.root if isinstance(workspace, Workspace) else Path(workspace)
    folder = root / "behaviours"
    folder.mkdir(parents=True, exist_ok=True)
    written: list[str] = []
    for name in EXAMPLES:
        path = folder / f"{name}.yaml"
        if overwrite or not path.exists():
            path.write_text(example_text(name), encoding="utf-8")
            written.append(str(path))
    taught = teach_example_skills(store, cell, overwrite=overwrite) if teach else []
    if teach:
        taught += teach_example_programs(store, cell, overwrite=overwrite)
    return {"behaviours": written, "skills": taught}


__all__ = ["EXAMPLES", "EXAMPLE_PROGRAMS", "ExampleGeometry", "example_poses", "example_text",
           "install_examples", "synthetic_plans", "teach_example_programs",
           "teach_example_skills"]
