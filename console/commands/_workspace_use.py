"""Which ``cell`` commands may create the workspace they are given (issue 16, item 6).

A command that only reads the workspace (lists, shows, checks, reports), or acts on something
that must already be in it (a job, a run, a skill, the server), cannot do anything useful in
a workspace that does not exist: given ``--home DIR`` or ``$CELL_HOME`` naming a folder that
does not exist -- usually a typo -- it exits 3 (not found) with one line that says how to
create one, instead of silently creating an empty workspace there. The commands that put
something into a workspace (``init``, ``run``, teaching, imports, ``server start``, ...) create
it as on first use. The default workspace (no ``--home``, no ``$CELL_HOME``) is always created
on first use.

:data:`WORKSPACE_USE` is the one table that decides it, per command path; a test checks that
it names every command with ``--home`` and nothing else. :func:`console.commands._common.
workspace` looks the running command up in it.
"""

from __future__ import annotations

from typing import Literal

import click

#: ``"existing"``: the command needs the workspace to exist (it reads, or acts on what is in
#: it); ``"creates"``: it creates the workspace when it does not exist.
WorkspaceUse = Literal["existing", "creates"]

#: Every ``cell`` command with ``--home``, by its path below ``cell``.
WORKSPACE_USE: dict[str, WorkspaceUse] = {
    "behaviours ls": "existing",
    "check": "existing",
    "graph": "existing",
    "init": "creates",
    "jobs cancel": "existing",
    "jobs ls": "existing",
    "jobs prune": "existing",
    "jobs result": "existing",
    "jobs show": "existing",
    "jobs status": "existing",
    "jobs stop-worker": "existing",
    "jobs watch": "existing",
    "kpi report": "existing",
    "layout accept": "existing",
    "layout batch": "creates",          # --submit queues a job
    "layout multistart": "creates",     # --submit queues a job
    "layout search": "creates",         # --submit queues a job
    "layout submit": "creates",
    "recover": "existing",
    "run": "creates",
    "runs abort": "existing",
    "runs autonomy": "existing",
    "runs confirm": "existing",
    "runs decline": "existing",
    "runs force": "existing",
    "runs ls": "existing",
    "runs pause": "existing",
    "runs preempt": "existing",
    "runs resume": "existing",
    "runs show": "existing",
    "server start": "creates",
    "server status": "existing",
    "server stop": "existing",
    "sim hexapods": "creates",
    "sim program": "existing",          # needs a taught program
    "sim rail": "creates",
    "sim snapshot": "existing",
    "sim status": "existing",
    "sim table": "creates",
    "skills export": "existing",
    "skills fit": "creates",
    "skills generalize": "existing",    # needs the family
    "skills history": "existing",
    "skills import": "creates",
    "skills learn": "creates",
    "skills ls": "existing",
    "skills mv": "existing",
    "skills plot": "existing",
    "skills restore": "existing",
    "skills rm": "existing",
    "skills rollout": "existing",
    "skills show": "existing",
    "skills store check": "existing",
    "skills store recover": "existing",
    "skills trash": "existing",
    "skills undelete": "existing",
    "skills where-used": "existing",
    "worker": "creates",
}


def command_path(ctx: click.Context) -> str:
    """The path of ``ctx``'s command below the top-level group: ``"skills store check"``."""
    names: list[str] = []
    while ctx.parent is not None:
        names.append(ctx.info_name or "")
        ctx = ctx.parent
    return " ".join(reversed(names))


def needs_existing_workspace() -> bool:
    """Whether the running command needs its workspace to exist (:data:`WORKSPACE_USE`);
    False outside a command (library use, the console)."""
    ctx = click.get_current_context(silent=True)
    return ctx is not None and WORKSPACE_USE.get(command_path(ctx)) == "existing"
