"""``cell skills fit | learn | generalize | rollout | plot``: teach motions and use them."""

from __future__ import annotations

import io
import json
from pathlib import Path
from typing import Any

import click
import numpy as np
from numpy.typing import NDArray

from engine.errors import BadInput
from engine.provenance import Provenance
from engine.store import Skill, SkillStore
from skills.aldmp import ALDMP
from skills.cartesian_dmp import CartesianDMP
from skills.dmp import DMP
from skills.family import SkillFamily

from ..csvio import (
    POSE_COLUMNS,
    Demonstration,
    joint_columns,
    read_demonstration,
    read_matrix,
    write_trajectory,
)
from ._common import data_command, emit, note, open_store
from .skills import skills

FloatArray = NDArray[np.float64]


def _cell_state(tool: str | None, cell: tuple[str, ...]) -> dict[str, Any]:
    state: dict[str, Any] = {}
    if tool:
        state["tool"] = tool
    for item in cell:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise BadInput(f"--cell takes KEY=VALUE (e.g. rail_position=0.35), got {item!r}")
        try:
            state[key] = json.loads(value)
        except ValueError:
            state[key] = value
    return state


def _store_skill(store: SkillStore, skill: Skill, overwrite: bool,
                 demonstration: dict[str, Any] | None = None) -> Skill:
    return store.put(skill, None, overwrite=overwrite, demonstration=demonstration)


def _stored_message(skill: Skill) -> str:
    return f"stored {skill.name} version {skill.version} ({skill.kind})"


def _summary(skill: Skill) -> dict[str, Any]:
    return {"name": skill.name, "kind": skill.kind, "version": skill.version,
            "written_by": skill.written_by, "written_at": skill.written_at}


def _ptp_payload(demo: Demonstration, v_max: float | None, a_max: float | None
                 ) -> dict[str, Any]:
    payload: dict[str, Any] = {"kind": "ptp", "space": demo.space, "goal": demo.y[-1].tolist(),
                               "start": demo.y[0].tolist()}
    if demo.space == "cartesian":
        for key in ("goal", "start"):
            q = np.asarray(payload[key][3:])
            payload[key] = payload[key][:3] + (q / np.linalg.norm(q)).tolist()
    if (v_max is None) != (a_max is None):
        raise BadInput("a trapezoidal move needs both --v-max and --a-max")
    if v_max is not None:
        if demo.space == "cartesian":
            raise BadInput("--v-max/--a-max apply to joint moves; Cartesian moves use "
                           "minimum-jerk timing with the demonstrated duration")
        payload.update(profile="trapezoidal", v_max=v_max, a_max=a_max)
    else:
        duration = float(demo.t[-1] - demo.t[0])
        payload.update(profile="minimum_jerk", duration=duration)
    return payload


@skills.command("fit")
@click.argument("demo", type=click.Path(dir_okay=False))
@click.option("--name", required=True, help="Skill name (a key: unique).")
@click.option("--kind", type=click.Choice(["aldmp", "dmp", "cartesian_dmp", "ptp"]),
              default="aldmp", show_default=True)
@click.option("--n-weights", type=int, default=20, show_default=True,
              help="Kernels per dimension.")
@click.option("--n-speed-weights", type=int, default=20, show_default=True,
              help="Speed-profile kernels (aldmp).")
@click.option("--v-max", type=float, default=None, help="ptp: joint velocity limit.")
@click.option("--a-max", type=float, default=None, help="ptp: joint acceleration limit.")
@click.option("--overwrite", is_flag=True, help="Replace the current version of NAME.")
@click.option("--robot", default="", help="Robot model the demonstration was taken on.")
@click.option("--tool", default=None, help="Tool mounted when taught.")
@click.option("--cell", multiple=True, help="Cell state KEY=VALUE (repeatable).")
@click.option("--description", default="", help="Free text.")
@data_command
def fit_command(home: str | None, as_json: bool, demo: str, name: str, kind: str,
                n_weights: int, n_speed_weights: int, v_max: float | None,
                a_max: float | None, overwrite: bool, robot: str, tool: str | None,
                cell: tuple[str, ...], description: str) -> None:
    """Fit a skill to a demonstration CSV (t,q1..qn or t,x,y,z,qw,qx,qy,qz) and store it."""
    d = read_demonstration(demo)
    if kind == "cartesian_dmp" and d.space != "cartesian":
        raise BadInput(f"{demo} holds joints; cartesian_dmp needs t,x,y,z,qw,qx,qy,qz")
    if kind in ("aldmp", "dmp") and d.space != "joint":
        raise BadInput(f"{demo} holds poses; use --kind cartesian_dmp (or ptp) for poses")
    if kind == "aldmp":
        payload = ALDMP.fit(d.t, d.y, n_weights, n_speed_weights).to_dict()
    elif kind == "dmp":
        payload = DMP.fit(d.t, d.y, n_weights).to_dict()
    elif kind == "cartesian_dmp":
        payload = CartesianDMP.fit(d.t, d.y, n_weights).to_dict()
    else:
        payload = _ptp_payload(d, v_max, a_max)
    prov = Provenance.now("teach", robot=robot, cell_state=_cell_state(tool, cell))
    skill = _store_skill(open_store(home), Skill(name, kind, payload, prov, description),
                         overwrite, d.to_dict())
    emit({"skill": _summary(skill)}, as_json, lambda: note(_stored_message(skill)))


@skills.command("learn")
@click.argument("family")
@click.argument("demos", nargs=-1, required=True, type=click.Path(dir_okay=False))
@click.option("--queries", required=True, type=click.Path(dir_okay=False),
              help="CSV with one query point per demonstration (same order).")
@click.option("--kind", type=click.Choice(["aldmp", "dmp"]), default="aldmp",
              show_default=True, help="Primitive fitted to each demonstration.")
@click.option("--n-weights", type=int, default=20, show_default=True)
@click.option("--n-speed-weights", type=int, default=20, show_default=True)
@click.option("--overwrite", is_flag=True, help="Replace the current version of FAMILY.")
@click.option("--robot", default="", help="Robot model.")
@data_command
def learn_command(home: str | None, as_json: bool, family: str, demos: tuple[str, ...],
                  queries: str, kind: str, n_weights: int, n_speed_weights: int,
                  overwrite: bool, robot: str) -> None:
    """Learn a skill family from demonstrations with query points (3.3.5)."""
    recorded = [read_demonstration(p) for p in demos]
    if any(r.space != "joint" for r in recorded):
        raise BadInput("skill families are learned from joint demonstrations (t,q1..qn)")
    Q = read_matrix(queries)
    if Q.shape[0] != len(recorded):
        raise BadInput(f"{queries} has {Q.shape[0]} query rows for {len(recorded)} "
                       "demonstrations; give one row per demonstration")
    fam = SkillFamily.fit([(r.t, r.y) for r in recorded], Q, kind=kind,  # type: ignore[arg-type]
                          n_weights=n_weights, n_speed_weights=n_speed_weights)
    prov = Provenance.now("teach", robot=robot)
    skill = _store_skill(open_store(home), Skill.from_object(family, fam, provenance=prov),
                         overwrite)
    emit({"skill": _summary(skill)}, as_json, lambda: note(
        _stored_message(skill) + f" from {len(recorded)} demonstrations"))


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
    fam_skill = store.get(family)
    if fam_skill.kind != "family":
        raise BadInput(f"{family} is a {fam_skill.kind}, not a family")
    fam = fam_skill.to_object()
    prim = fam.generalize(np.asarray(values, dtype=np.float64))
    payload = prim.to_dict()
    if as_name is None:
        emit({"query": list(values), "skill": payload}, as_json, lambda: note(
            f"generalised {family} at {list(values)} -> {payload['kind']}; pass --as NAME to "
            "store it"))
        return
    origin = {"family": family, "version": fam_skill.version, "query": list(values)}
    prov = Provenance.now("learned", robot=fam_skill.provenance.robot
                          if fam_skill.provenance else "", origin=origin)
    skill = _store_skill(store, Skill(as_name, payload["kind"], payload, prov), overwrite)
    emit({"skill": _summary(skill), "query": list(values)}, as_json,
         lambda: note(_stored_message(skill)))


def reproduce(skill: Skill, dt: float) -> tuple[FloatArray, FloatArray, list[str]]:
    """Roll a stored skill out: ``t`` (K,), ``y`` (K, d) and the CSV column names."""
    if dt <= 0:
        raise BadInput(f"--dt must be > 0, got {dt}")
    kind = skill.kind
    if kind in ("dmp", "aldmp"):
        t, y = skill.to_object().rollout(dt)
        return t, y, joint_columns(y.shape[1])
    if kind == "cartesian_dmp":
        t, y = skill.to_object().rollout(dt)
        return t, y, list(POSE_COLUMNS)
    if kind == "ptp":
        return _ptp_rollout(skill.payload, dt)
    raise BadInput(f"{skill.name} is a {kind}; rollout works on dmp, aldmp, cartesian_dmp and "
                   "ptp skills" + (" (generalize the family first)" if kind == "family" else ""))


def _ptp_rollout(p: dict[str, Any], dt: float) -> tuple[FloatArray, FloatArray, list[str]]:
    from skills.ptp import minimum_jerk, minimum_jerk_pose, trapezoidal_trajectory

    if "start" not in p:
        raise BadInput("this ptp skill stores no start; it can only be run from the robot's "
                       "current position")
    if p.get("profile", "trapezoidal" if "v_max" in p else "minimum_jerk") == "trapezoidal":
        traj = trapezoidal_trajectory(p["start"], p["goal"], p["v_max"], p["a_max"], dt)
        return traj.t, traj.y, joint_columns(traj.y.shape[1])
    duration = float(p["duration"])
    n = int(np.ceil(duration / dt - 1e-9))
    t = np.minimum(np.arange(n + 1) * dt, duration)
    if p["space"] == "cartesian":
        return t, minimum_jerk_pose(p["start"], p["goal"], duration, t).pose, list(POSE_COLUMNS)
    traj = minimum_jerk(p["start"], p["goal"], duration, t)
    return traj.t, traj.y, joint_columns(traj.y.shape[1])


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
              help="PNG file.")
@click.option("--dt", type=float, default=0.002, show_default=True)
@data_command
def plot_command(home: str | None, as_json: bool, name: str, out: str, dt: float) -> None:
    """Plot demonstration vs reproduction (and the speed profile of an AL-DMP) to a PNG."""
    from ..plots import plot_skill

    store = open_store(home)
    skill = store.get(name)
    t, y, columns = reproduce(skill, dt)
    demo_dict = store.demonstration(name)
    demo = Demonstration.from_dict(demo_dict) if demo_dict else None
    plot_skill(Path(out), name, skill.kind, t, y, columns, demo)
    emit({"name": name, "file": out}, as_json, lambda: note(f"wrote {out}"))
