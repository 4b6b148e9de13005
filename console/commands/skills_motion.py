"""``cell skills fit | learn | generalize | rollout | plot``: teach motions and use them.

Teaching goes through :mod:`engine.operations.teach` (the same pipeline as the console's Teach
screen): prepare (fit and check everything), then store; a name that exists needs
``--overwrite`` and is refused with who wrote it and when.
"""

from __future__ import annotations

import io
import json
from pathlib import Path
from typing import Any, cast

import click
import numpy as np
from numpy.typing import NDArray

from engine.demonstration import Demonstration
from engine.errors import BadInput, excerpt
from engine.operations import teach
from engine.operations.rollout import reproduce
from engine.provenance import Provenance
from engine.store import Skill, SkillStore

from ..csvio import read_demonstration, read_matrix, write_trajectory
from ._common import FIGURE_SUFFIXES, check_output, data_command, emit, note, open_store
from .skills import skills

FloatArray = NDArray[np.float64]
_PAUSES = click.option(
    "--pauses", type=click.Choice(teach.PAUSE_OPTIONS), default=teach.FitOptions().pauses,
    show_default=True,
    help="Where the demonstration stops or slows to a standstill: remove = cut the "
         "standstills out of the timing (the path keeps every point the arm moved through); "
         "refuse = fit as recorded, an aldmp then refuses a demonstration that stops inside "
         "(thesis 3.3.1) and names the times; split = name the regular segments it splits "
         "into (a skill holds one primitive).")


def _cell_state(tool: str | None, cell: tuple[str, ...]) -> dict[str, Any]:
    state: dict[str, Any] = {}
    if tool:
        state["tool"] = tool
    for item in cell:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise BadInput(f"--cell takes KEY=VALUE (e.g. rail_position=0.35), got {excerpt(item)}")
        try:
            state[key] = json.loads(value)
        except ValueError:
            state[key] = value
    return state


def _store(store: SkillStore, prepared: teach.Prepared, overwrite: bool) -> Skill:
    """Store a prepared skill; an existing name without ``--overwrite`` is the store's
    Conflict (who wrote the current version and when)."""
    existing = prepared.existing
    return teach.commit(store, prepared, existing.version
                        if overwrite and existing is not None else None)


def _stored_message(skill: Skill, prepared: teach.Prepared) -> str:
    cut = (f", {prepared.standstill_seconds:.2f} s of standstill cut out"
           if prepared.standstill_seconds else "")
    return f"stored {skill.name} version {skill.version} ({skill.kind}){cut}"


def _summary(skill: Skill) -> dict[str, Any]:
    return {"name": skill.name, "kind": skill.kind, "version": skill.version,
            "written_by": skill.written_by, "written_at": skill.written_at}


@skills.command("fit")
@click.argument("demo", type=click.Path(dir_okay=False))
@click.option("--name", required=True, help="Skill name (a key: unique).")
@click.option("--kind", type=click.Choice(teach.DEMONSTRATION_KINDS),
              default=teach.DEMONSTRATION_KINDS[0], show_default=True)
@click.option("--n-weights", type=int, default=20, show_default=True,
              help="Kernels per dimension.")
@click.option("--n-speed-weights", type=int, default=20, show_default=True,
              help="Speed-profile kernels (aldmp).")
@click.option("--v-max", type=float, default=None, help="ptp: joint velocity limit.")
@click.option("--a-max", type=float, default=None, help="ptp: joint acceleration limit.")
@_PAUSES
@click.option("--overwrite", is_flag=True, help="Replace the current version of NAME.")
@click.option("--robot", default="", help="Robot model the demonstration was taken on.")
@click.option("--tool", default=None, help="Tool mounted when taught.")
@click.option("--cell", multiple=True, help="Cell state KEY=VALUE (repeatable).")
@click.option("--description", default="", help="Free text.")
@data_command
def fit_command(home: str | None, as_json: bool, demo: str, name: str, kind: str,
                n_weights: int, n_speed_weights: int, v_max: float | None,
                a_max: float | None, pauses: str, overwrite: bool, robot: str,
                tool: str | None, cell: tuple[str, ...], description: str) -> None:
    """Fit a skill to a demonstration CSV (t,q1..qn or t,x,y,z,qw,qx,qy,qz) and store it."""
    d = read_demonstration(demo)
    options = teach.FitOptions(n_weights=n_weights, n_speed_weights=n_speed_weights,
                               v_max=v_max, a_max=a_max, pauses=cast(teach.Pauses, pauses))
    prov = Provenance.now("teach", robot=robot, cell_state=_cell_state(tool, cell))
    store = open_store(home)
    prepared = teach.prepare_demonstration(store, name, kind, d, provenance=prov,
                                           options=options, description=description)
    skill = _store(store, prepared, overwrite)
    emit({"skill": _summary(skill), "standstill_seconds": prepared.standstill_seconds},
         as_json, lambda: note(_stored_message(skill, prepared)))


@skills.command("learn")
@click.argument("family")
@click.argument("demos", nargs=-1, required=True, type=click.Path(dir_okay=False))
@click.option("--queries", required=True, type=click.Path(dir_okay=False),
              help="CSV with one query point per demonstration (same order).")
@click.option("--kind", type=click.Choice(teach.FAMILY_KINDS), default=teach.FAMILY_KINDS[0],
              show_default=True, help="Primitive fitted to each demonstration.")
@click.option("--n-weights", type=int, default=20, show_default=True)
@click.option("--n-speed-weights", type=int, default=20, show_default=True)
@_PAUSES
@click.option("--overwrite", is_flag=True, help="Replace the current version of FAMILY.")
@click.option("--robot", default="", help="Robot model.")
@data_command
def learn_command(home: str | None, as_json: bool, family: str, demos: tuple[str, ...],
                  queries: str, kind: str, n_weights: int, n_speed_weights: int,
                  pauses: str, overwrite: bool, robot: str) -> None:
    """Learn a skill family from demonstrations with query points (3.3.5)."""
    recorded = [read_demonstration(p) for p in demos]
    Q = read_matrix(queries)
    options = teach.FitOptions(n_weights=n_weights, n_speed_weights=n_speed_weights,
                               pauses=cast(teach.Pauses, pauses),
                               family_kind=cast(teach.PrimitiveKind, kind))
    store = open_store(home)
    prepared = teach.prepare_family(store, family, recorded, Q,
                                    provenance=Provenance.now("teach", robot=robot),
                                    options=options)
    skill = _store(store, prepared, overwrite)
    emit({"skill": _summary(skill)}, as_json, lambda: note(
        _stored_message(skill, prepared) + f" from {len(recorded)} demonstrations"))


@skills.command("generalize", context_settings={"ignore_unknown_options": True})
@click.argument("family")
@click.option("--query", "query_flag", is_flag=True, required=True,
              help="Followed by the query values v1 v2 ...")
@click.argument("values", nargs=-1, type=float, required=True)
@click.option("--as", "as_name", default=None, help="Store the result under this name.")
@click.option("--overwrite", is_flag=True, help="Replace the current version of --as NAME.")
@data_command
def generalize_command(home: str | None, as_json: bool, family: str, query_flag: bool,
                       values: tuple[float, ...], as_name: str | None,
                       overwrite: bool) -> None:
    """Generalise FAMILY to a new query: `generalize FAMILY --query v1 v2 ... [--as NAME]`."""
    store = open_store(home)
    if as_name is None:
        _, payload = teach.generalize_family(store, family, values)
        emit({"query": list(values), "skill": payload}, as_json, lambda: note(
            f"generalised {family} at {list(values)} -> {payload['kind']}; pass --as NAME to "
            "store it"))
        return
    prepared = teach.prepare_generalized(store, as_name, family, values)
    skill = _store(store, prepared, overwrite)
    emit({"skill": _summary(skill), "query": list(values)}, as_json,
         lambda: note(_stored_message(skill, prepared)))


@skills.command("rollout")
@click.argument("name")
@click.option("--dt", type=float, default=0.001, show_default=True, help="Time step [s].")
@click.option("--out", "out", type=click.Path(dir_okay=False, allow_dash=True), default="-",
              show_default=True, help="CSV file (t,q1..qn or t,x,y,z,qw,qx,qy,qz); - = stdout.")
@data_command
def rollout_command(home: str | None, as_json: bool, name: str, dt: float, out: str) -> None:
    """Reproduce a skill's motion at a constant time step and write it as CSV."""
    skill = open_store(home).get(name)
    t, y, columns = reproduce(skill, dt)
    if out == "-":
        if as_json:
            emit({"name": name, "columns": ["t", *columns], "t": t.tolist(), "y": y.tolist()},
                 True, lambda: None)
        else:
            buf = io.StringIO()
            write_trajectory(buf, t, y, columns)
            click.echo(buf.getvalue(), nl=False)
        return
    with Path(out).open("w", encoding="utf-8", newline="") as f:
        write_trajectory(f, t, y, columns)
    emit({"name": name, "file": out, "samples": int(t.size), "duration": float(t[-1])},
         as_json, lambda: note(f"wrote {t.size} samples ({t[-1]:.3f} s) to {out}"))


@skills.command("plot")
@click.argument("name")
@click.option("--out", "out", type=click.Path(dir_okay=False), required=True,
              help="Figure file (.png, .svg or .pdf).")
@click.option("--dt", type=float, default=0.002, show_default=True)
@data_command
def plot_command(home: str | None, as_json: bool, name: str, out: str, dt: float) -> None:
    """Plot demonstration vs reproduction (and the speed profile of an AL-DMP) to a PNG."""
    from ..plots import plot_skill

    check_output(out, suffixes=FIGURE_SUFFIXES)
    store = open_store(home)
    skill = store.get(name)
    t, y, columns = reproduce(skill, dt)
    demo_dict = store.demonstration(name)
    demo = Demonstration.from_dict(demo_dict, name) if demo_dict else None
    plot_skill(Path(out), name, skill.kind, t, y, columns, demo)
    emit({"name": name, "file": out}, as_json, lambda: note(f"wrote {out}"))
