"""Benchmark of the behaviour engine (issue 6): transition overhead, tick overhead, validation.

Run with::

    .venv/bin/python bench/bench_behaviours.py [--quick] [--no-fail] [--out RESULT.json]

Figures (wall time, medians over repeats), on the scripted fake cell (instant devices, manual
clock), so only the engine is measured:

* ``transition``: a full run of a chain of N one-tick states divided by its transitions —
  includes the tick, ``on_exit``, the `transitions` machine, journal entries, command polling
  and the run's start/end (validation, lock, flush) amortised;
* ``machine.fire``: the `transitions` HierarchicalMachine step alone;
* ``tick``: one tick of a state that keeps running (command poll, update, clock);
* ``validate 200``: :func:`load_tree` + :func:`check` of a 200-state behaviour with skill
  look-ups in a real store and device checks against the cell;
* ``run start+end``: a one-state run (validation, lock, journal, release).

Exits 1 when a goal is missed (``--no-fail``: never).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, ClassVar

from engine.behaviours.executor import Executor, RunOptions
from engine.behaviours.format import load_tree
from engine.behaviours.journal import StoreSkills
from engine.behaviours.machine import BehaviourMachine
from engine.behaviours.state import ArgSpec, Context, State
from engine.behaviours.validate import check
from engine.fake import default_fake_cell
from engine.store import Skill, SkillStore

GOALS_MS = {"transition": 1.0, "tick": 0.2, "validate 200": 50.0, "run start+end": 100.0}


class Step(State):
    """``done`` after ``ticks`` ticks."""

    ARGS: ClassVar[dict[str, ArgSpec]] = {
        "ticks": ArgSpec("integer", required=False, default=1),
        "skill": ArgSpec("skill", required=False, kinds=("joint_pose",))}

    def on_enter(self, ctx: Context) -> None:
        self.n = 0

    def update(self, ctx: Context) -> str | None:
        self.n += 1
        return "done" if self.n >= int(self.args.get("ticks") or 1) else None


REGISTRY: dict[str, type[State]] = {"step": Step}


def chain(folder: Path, n: int, ticks: int = 1, skill: bool = False) -> Path:
    """A behaviour of ``n`` states in a row."""
    arg = ", skill: home" if skill else ""
    lines = ["outcomes: [finished, failed]", "states:"]
    for i in range(n):
        nxt = f"s{i + 1}" if i + 1 < n else "finished"
        lines.append(f"  s{i}: {{type: step, args: {{ticks: {ticks}{arg}}}, transitions: "
                     f"{{done: {nxt}, failed: failed}}}}")
    path = folder / f"chain_{n}_{ticks}_{int(skill)}.yaml"
    path.write_text("\n".join(lines) + "\n")
    return path


def median_ms(fn: Any, repeat: int) -> tuple[float, float]:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1e3)
    times.sort()
    return statistics.median(times), times[int(0.95 * (len(times) - 1))]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--no-fail", action="store_true")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)
    repeat = 3 if args.quick else 10
    n = 50 if args.quick else 200
    rows: list[tuple[str, float, float, str]] = []
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        store = SkillStore(root / "store")
        cell = default_fake_cell()
        store.put(Skill(name="home", kind="joint_pose", payload={"q": [0.0] * 7}))
        tree = load_tree(chain(root, n))

        def full_run() -> None:
            r = Executor(tree, cell=cell, store=store, registry=REGISTRY,
                         options=RunOptions(autonomy="full")).run()
            assert r.ok, r

        med, p95 = median_ms(full_run, repeat)
        rows.append(("transition", med / n, p95 / n, f"run of {n} states / {n} transitions"))

        machine = BehaviourMachine(tree)

        def fire_all() -> None:
            machine.start_at("s0")
            for _ in range(n):
                machine.fire("done")

        med, p95 = median_ms(fire_all, repeat)
        rows.append(("machine.fire", med / n, p95 / n, "transitions HSM step alone"))

        ticks = 500 if args.quick else 2000
        long = load_tree(chain(root, 1, ticks=ticks))

        def long_run() -> None:
            Executor(long, cell=cell, store=store, registry=REGISTRY).run()

        one = load_tree(chain(root, 1))
        med1, p951 = median_ms(lambda: Executor(one, cell=cell, store=store,
                                                registry=REGISTRY).run(), repeat)
        med, p95 = median_ms(long_run, repeat)
        rows.append(("tick", (med - med1) / ticks, (p95 - med1) / ticks,
                     f"one state running {ticks} ticks"))
        rows.append(("run start+end", med1, p951, "one-state run: validate, lock, journal"))

        big = chain(root, 200, skill=True)

        def validate() -> None:
            b = load_tree(big)
            assert check(b, registry=REGISTRY, skills=StoreSkills(store), cell=cell) == []

        med, p95 = median_ms(validate, repeat)
        rows.append(("validate 200", med, p95, "200 states, each with a skill look-up"))

    width = max(len(r[0]) for r in rows)
    print("Behaviour engine benchmark (fake cell; wall time)")
    print(f"{'figure':<{width}}  {'median ms':>10}  {'p95 ms':>9}  {'goal ms':>8}  status  note")
    failed = False
    results = []
    for name, med, p95, note in rows:
        goal = GOALS_MS.get(name)
        status = "-" if goal is None else "PASS" if med <= goal else "FAIL"
        failed |= status == "FAIL"
        goal_txt = "-" if goal is None else f"<= {goal:g}"
        print(f"{name:<{width}}  {med:>10.3f}  {p95:>9.3f}  {goal_txt:>8}  {status:<6}  {note}")
        results.append({"name": name, "median_ms": med, "p95_ms": p95, "goal_ms": goal,
                        "status": status, "note": note})
    if args.out is not None:
        args.out.write_text(json.dumps({"quick": args.quick, "figures": results}, indent=2))
    return 0 if args.no_fail or not failed else 1


if __name__ == "__main__":
    sys.exit(main())
