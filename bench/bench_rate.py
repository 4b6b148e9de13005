"""Run@Rate benchmark (issue 15, thesis 4.1.3): what the variation model costs, and whether a
short Run@Rate of X07 in the simulated cell spreads like Table 4.4.

    .venv/bin/python bench/bench_rate.py                  # 10 runs on + 10 off, interleaved
    .venv/bin/python bench/bench_rate.py --runs 40 --plot rate.png --sensitivity 10
    .venv/bin/python bench/bench_rate.py --quick          # smoke test: 3 + 3 runs

One simulated cell without a server, the example workspace installed on it (``cell init``), X07
run again and again through the executor (as ``cell run headlight_x07 --autonomy full``):
runs with every variation source on and with every source off alternate in the same process,
each with its own seed (:func:`engine.operations.runs.run_seeds` of ``--seed``), so the cost is
measured on the same cell under the same load, after one warm-up pair that is not counted.

Reported: the load average before and after; wall and CPU time per run on and off (medians);
the variation's cost, fastest run on / fastest run off - 1 of the process's CPU time (goal
<= 10 % of a run; CPU time, because the machine is shared and another process's load lengthens
a wall time more than the CPU time this process spends; the fastest run, as ``timeit`` takes
it, because it is the least disturbed one; the wall-time figure and the median over the pairs
are printed beside it) and the CPU time of the variation model's own code per run (a micro
benchmark of its draws and readings: the part of the cost that is not noise); per measured
KPI of the "on" runs: mu, sigma, Cp, Cpk next to Table 4.4 (goals: sigma within a factor 2 of
0.11 / 0.10 mm and Cpk on the same side of 1.33; SKIPPED with fewer than 10 runs, too few to
estimate sigma to a factor 2); with ``--sensitivity N``: sigma of each KPI from N runs with one
source on at a time (N = 10 estimates a sigma to about +-25 %). Exits 1 when a goal fails
(``--no-fail``: 0).
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import copy  # noqa: E402
import json  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from engine.behaviours.examples import install_examples  # noqa: E402
from engine.behaviours.executor import Executor, RunOptions  # noqa: E402
from engine.behaviours.format import load_tree  # noqa: E402
from engine.kpi import CPK_REQUIRED, KpiStats, kpi_statistics, run_samples  # noqa: E402
from engine.operations.runs import run_seeds  # noqa: E402
from engine.store import SkillStore  # noqa: E402
from sim.cell import make_sim_cell  # noqa: E402
from sim.cell.variation import (  # noqa: E402
    DEFAULT_VARIATION,
    SOURCES,
    VariationConfig,
    draw_run_variation,
    parse_variation,
    seated_reading,
)

#: Table 4.4 (thesis): heat shield and screw height.
TABLE_4_4 = {"heat_shield_height": {"mean": 10.97, "std": 0.11, "cp": 1.49, "cpk": 1.40},
             "screw_height": {"mean": 22.36, "std": 0.10, "cp": 1.63, "cpk": 1.40}}
COST_GOAL = 0.10


def _variation(on: set[str]) -> Any:
    doc = copy.deepcopy(DEFAULT_VARIATION)
    for s in SOURCES:
        doc[s]["enabled"] = s in on
    return parse_variation(doc)


class Bench:
    """One cell and workspace; :meth:`run` makes one X07 run with a variation config."""

    def __init__(self, folder: Path) -> None:
        self.cell = make_sim_cell(None, 0)
        self.store = SkillStore(folder / "store")
        install_examples(folder, self.store, self.cell)
        self.tree = load_tree(folder / "behaviours" / "headlight_x07.yaml",
                              folder / "behaviours")

    def run(self, on: set[str], seed: int) -> tuple[float, float, str, list[dict[str, Any]]]:
        """Wall and CPU time [s] of one run (the reseed included), its outcome and KPIs."""
        t0, c0 = time.perf_counter(), time.process_time()
        self.cell.use_variation(_variation(on))
        self.cell.reseed(seed)
        res = Executor(self.tree, cell=self.cell, store=self.store,
                       options=RunOptions(autonomy="full", tick=0.05, seed=seed)).run()
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        return wall, cpu, res.outcome, run_samples(self.store.db, last=1)[0].kpis


def model_seconds_per_run(cfg: VariationConfig, seed: int, repeats: int = 300) -> float:
    """CPU time [s] of the variation model's own code for one X07 run: the run's draw, three
    grasps, one fastening and four station readings (:mod:`sim.cell.variation`), the mean
    over ``repeats`` runs. The physics it sets in motion is in the on/off comparison."""
    tool = np.eye(4)
    tool[2, 3] = 0.911
    c0 = time.process_time()
    for i in range(repeats):
        v = draw_run_variation(cfg, seed + i)
        grasps = [v.grasp_offset() for _ in range(3)]
        v.torque_factor()
        v.screw_seating()
        for k in range(4):
            offset, slip = grasps[min(k, 2)]
            part2tool = np.eye(4)
            part2tool[:3, 3] = offset
            seated_reading("part", "gripper", tool, np.eye(4), v.housing_delta, part2tool, slip,
                           v.dimension(f"part{k}"), 0.0, v.station_noise(), cfg.insertion)
    return (time.process_time() - c0) / repeats


def _fmt(v: float | None, digits: int = 3) -> str:
    return "n/a" if v is None else f"{v:.{digits}f}"


def _kpi_rows(stats: list[KpiStats]) -> list[str]:
    rows = [f"{'KPI':<22}{'n':>4}{'ok %':>8}{'mean':>9}{'sigma':>8}{'Cp':>7}{'Cpk':>7}"
            f"   thesis mean/sigma/Cp/Cpk"]
    for k in stats:
        ref = TABLE_4_4.get(k.name)
        thesis = "" if ref is None else \
            f"   {ref['mean']:.2f} / {ref['std']:.2f} / {ref['cp']:.2f} / {ref['cpk']:.2f}"
        rows.append(f"{k.name:<22}{k.n:>4}{k.success_rate:>8.1f}{_fmt(k.mean):>9}"
                    f"{_fmt(k.std):>8}{_fmt(k.cp, 2):>7}{_fmt(k.cpk, 2):>7}{thesis}")
    return rows


#: Fewer "on" runs than this: the sigma and Cpk goals are SKIPPED (too few to estimate sigma).
MIN_RUNS_FOR_SIGMA = 10


def _load() -> str:
    return " ".join(f"{v:.2f}" for v in os.getloadavg()) + f" ({os.cpu_count()} CPUs)"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=None, help="runs with the variation on "
                        "(and as many off); default 10, --quick 3")
    parser.add_argument("--quick", action="store_true", help="3 + 3 runs (smoke test)")
    parser.add_argument("--seed", type=int, default=2026, help="base seed")
    parser.add_argument("--sensitivity", type=int, default=0, metavar="N",
                        help="also N runs per source with one source on at a time")
    parser.add_argument("--plot", type=Path, default=None, help="Fig. 4.3-style PNG")
    parser.add_argument("--json", type=Path, default=None, help="write the results here")
    parser.add_argument("--no-fail", action="store_true", help="always exit 0")
    args = parser.parse_args(argv)
    n_runs = args.runs or (3 if args.quick else 10)
    if n_runs < 1:
        parser.error(f"--runs: expected at least 1, got {n_runs}")

    load_before = _load()
    print(f"load average before: {load_before}", flush=True)
    with tempfile.TemporaryDirectory(prefix="bench_rate_") as tmp:
        bench = Bench(Path(tmp))
        seeds = run_seeds(args.seed, 2 * n_runs + 2)
        for mode in ("on", "off"):                      # warm-up pair, not counted
            bench.run(set(SOURCES) if mode == "on" else set(), seeds[-1 - (mode == "off")])
        walls: dict[str, list[float]] = {"on": [], "off": []}
        cpus: dict[str, list[float]] = {"on": [], "off": []}
        records: list[dict[str, Any]] = []
        outcomes: list[str] = []
        for i in range(n_runs):
            for mode in ("on", "off"):
                seed = seeds[2 * i + (mode == "off")]
                wall, cpu, outcome, kpis = bench.run(set(SOURCES) if mode == "on" else set(),
                                                     seed)
                walls[mode].append(wall)
                cpus[mode].append(cpu)
                if mode == "on":
                    records += kpis
                    outcomes.append(outcome)
                print(f"run {i + 1}/{n_runs} variation {mode:<3} seed {seed}: {outcome}, "
                      f"{wall:.2f} s wall, {cpu:.2f} s CPU", flush=True)
        sensitivity: dict[str, dict[str, float | None]] = {}
        for source in SOURCES if args.sensitivity else ():
            recs: list[dict[str, Any]] = []
            for seed in run_seeds(args.seed + 1, args.sensitivity):
                recs += bench.run({source}, seed)[3]
            sensitivity[source] = {k.name: k.std for k in kpi_statistics(recs)
                                   if not k.binary}
            print(f"sensitivity {source}: " + ", ".join(
                f"{n} sigma {_fmt(s, 4)}" for n, s in sensitivity[source].items()), flush=True)
        bench.cell.close()
    load_after = _load()

    med = statistics.median
    cost = min(cpus["on"]) / min(cpus["off"]) - 1.0
    cost_median = med([a / b - 1.0 for a, b in zip(cpus["on"], cpus["off"], strict=True)])
    cost_wall = min(walls["on"]) / min(walls["off"]) - 1.0
    model = model_seconds_per_run(_variation(set(SOURCES)), args.seed)
    stats = list(kpi_statistics(records))
    print()
    print(f"load average after: {load_after}")
    print(f"time per X07 run (median of {n_runs}): variation on {med(walls['on']):.3f} s wall /"
          f" {med(cpus['on']):.3f} s CPU, off {med(walls['off']):.3f} s wall / "
          f"{med(cpus['off']):.3f} s CPU")
    print(f"variation cost (fastest of {n_runs} runs on / off - 1): {100 * cost:+.1f} % CPU "
          f"time (goal <= {100 * COST_GOAL:.0f} %), {100 * cost_wall:+.1f} % wall time; median of "
          f"the pairs {100 * cost_median:+.1f} % CPU time")
    print(f"variation model's own code: {1e6 * model:.0f} us CPU per run "
          f"({100 * model / med(cpus['on']):.3f} % of a run)")
    print(f"runs finished: {outcomes.count('finished')}/{len(outcomes)}")
    print()
    for row in _kpi_rows(stats):
        print(row)
    Status = str
    goals: list[tuple[str, Status]] = [
        (f"variation cost <= {100 * COST_GOAL:.0f} % (CPU time, same process)",
         "PASS" if cost <= COST_GOAL else "FAIL"),
        ("every run with the variation on finished",
         "PASS" if outcomes.count("finished") == len(outcomes) else "FAIL")]
    few = n_runs < MIN_RUNS_FOR_SIGMA
    for k in stats:
        ref = TABLE_4_4.get(k.name)
        if ref is None:
            continue
        sigma_ok = k.std is not None and ref["std"] / 2 <= k.std <= 2 * ref["std"]
        cpk_ok = k.cpk is not None and k.cpk >= CPK_REQUIRED
        for name, ok in ((f"{k.name}: sigma within x2 of {ref['std']}", sigma_ok),
                         (f"{k.name}: Cpk on the thesis's side of {CPK_REQUIRED}", cpk_ok)):
            goals.append((name, "SKIPPED" if few else "PASS" if ok else "FAIL"))
    if sensitivity:
        print()
        names = sorted({n for d in sensitivity.values() for n in d})
        print(f"{'source alone':<24}" + "".join(f"{n:>22}" for n in names))
        for source, d in sensitivity.items():
            print(f"{source:<24}" + "".join(f"{_fmt(d.get(n), 4):>22}" for n in names))
    print()
    for name, status in goals:
        note = f" ({n_runs} runs < {MIN_RUNS_FOR_SIGMA})" if status == "SKIPPED" else ""
        print(f"{status:<8}{name}{note}")
    if args.plot is not None:
        from console.commands.kpi import plot_kpis

        print(f"plot: {args.plot} ({plot_kpis(stats, args.plot)} panels)")
    if args.json is not None:
        args.json.write_text(json.dumps({
            "runs": n_runs, "quick": args.quick, "seed": args.seed,
            "load_before": load_before, "load_after": load_after,
            "wall_on": walls["on"], "wall_off": walls["off"], "cpu_on": cpus["on"],
            "cpu_off": cpus["off"], "cost": cost, "cost_wall": cost_wall,
            "cost_median_pairs": cost_median, "model_seconds_per_run": model,
            "kpis": [k.to_dict() for k in stats], "sensitivity": sensitivity,
            "goals": [{"name": n, "status": st} for n, st in goals]}, indent=2))
    failed = [n for n, st in goals if st == "FAIL"]
    return 0 if args.no_fail or not failed else 1


if __name__ == "__main__":
    raise SystemExit(main())
