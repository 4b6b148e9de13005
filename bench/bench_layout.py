"""Layout optimiser benchmarks (issue 3; thesis 4.2.1 and 4.2.2).

    .venv/bin/python bench/bench_layout.py                  # 20-case table, 5 seeds, + study
    .venv/bin/python bench/bench_layout.py --seeds 1 --multistart 10 --json out.json

B1, the thesis's 20-case table (4.2.2): M = 2..6 modular workpieces x N = 3..6 hexapods, each
workpiece with N randomly chosen arms (a-f, up or down), problem (3.17) with the base
non-overlap (3.18), a_h = 0.28 m, bases free in all six coordinates, lambda_r = 0.1,
lambda_o = 1, xi_max = pi/6, the thesis's initial guess, single start. Per case: build and solve
wall time (median over seeds), IPOPT iterations, statuses, the largest max violation of the
NumPy re-check. Goals: every feasible case max violation <= 1e-8, median solve <= 0.2 s, the
whole table (single start, builds included) <= 30 s.

B2, the constraint study of 4.2.1: 3 workpieces x 4 anchors; (3.17) alone, + planar bases
(4.4), + area |x|, |y| <= 0.2 (4.5), + base distance 0.28 m (4.6).

The hexapod and workpiece dimensions are ASSUMED (none are published), so only iteration
counts compare with the thesis; its times are MATLAB fmincon on an i7-4790K.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from sim.hexapod import HexapodGeometry, default_geometry  # noqa: E402
from sim.layout.modular import modular_problem  # noqa: E402
from sim.layout.nlp import LayoutNLP  # noqa: E402
from sim.layout.optimise import optimise  # noqa: E402
from sim.layout.verify import base_distances  # noqa: E402


def _case_seed(m: int, n: int, s: int) -> int:
    return 1000 * m + 10 * n + s


def scaled_geometry(scale: float) -> HexapodGeometry:
    """The default geometry with every length (joints, legs, z0, C_i offset) scaled."""
    g = default_geometry()
    return dataclasses.replace(
        g, base_joints=g.base_joints * scale, top_joints=g.top_joints * scale,
        leg_length=(g.leg_length[0] * scale, g.leg_length[1] * scale),
        neutral_height=g.neutral_height * scale,
        centering=np.concatenate([g.centering[:3] * scale, g.centering[3:]]))


def run_table(seeds: int, multistart: int, progress: bool,
              geometry: HexapodGeometry | None = None, expand: bool | None = None
              ) -> list[dict[str, Any]]:
    """Every (M, N, seed) run of B1."""
    runs = []
    for m in range(2, 7):
        for n in range(3, 7):
            for s in range(seeds):
                problem = modular_problem(m, n, seed=_case_seed(m, n, s), bases="free",
                                          min_base_distance=0.28, geometry=geometry)
                t = time.perf_counter()
                nlp = LayoutNLP(problem, expand=expand)
                sol = optimise(problem, nlp=nlp)
                wall = time.perf_counter() - t
                run = {"M": m, "N": n, "seed": s, "status": sol.status,
                       "solver_status": sol.solver_status, "iterations": sol.iterations,
                       "build": sol.build_seconds, "solve": sol.solve_seconds, "wall": wall,
                       "max_violation": sol.max_violation, "objective": sol.objective,
                       "n_x": nlp.n_x, "n_rows": nlp.n_rows}
                if multistart > 1:
                    t = time.perf_counter()
                    ms = optimise(problem, starts=multistart, seed=s, nlp=nlp)
                    run.update(ms_status=ms.status, ms_objective=ms.objective,
                               ms_seconds=time.perf_counter() - t)
                runs.append(run)
                if progress:
                    print(f"  {m}x{n} seed {s}: {sol.status} {sol.iterations} it "
                          f"{sol.solve_seconds:.3f} s", file=sys.stderr)
    return runs


def table_markdown(runs: list[dict[str, Any]], multistart: int) -> str:
    """Per-case rows and the totals of B1."""
    head = ("| M×N | n_x | rows | build s (med) | solve s (med) | iterations (min–max) | "
            "statuses | max violation |")
    lines = [head, "|---|---|---|---|---|---|---|---|"]
    if multistart > 1:
        lines[0] += f" best-of-{multistart} improves >1% |"
        lines[1] += "---|"
    for m in range(2, 7):
        for n in range(3, 7):
            rs = [r for r in runs if r["M"] == m and r["N"] == n]
            if not rs:
                continue
            st: dict[str, int] = {}
            for r in rs:
                st[r["status"]] = st.get(r["status"], 0) + 1
            feas = [r["max_violation"] for r in rs if r["status"] == "optimal"]
            its = [r["iterations"] for r in rs]
            row = (f"| {m}×{n} | {rs[0]['n_x']} | {rs[0]['n_rows']} | "
                   f"{statistics.median(r['build'] for r in rs):.3f} | "
                   f"{statistics.median(r['solve'] for r in rs):.3f} | "
                   f"{min(its)}–{max(its)} | "
                   + ", ".join(f"{k} {v}" for k, v in sorted(st.items())) + " | "
                   + (f"{max(feas):.1e}" if feas else "–") + " |")
            if multistart > 1:
                better = sum(1 for r in rs if r["status"] == "optimal"
                             and r.get("ms_status") == "optimal"
                             and r["ms_objective"] < 0.99 * r["objective"])
                row += f" {better}/{len(rs)} |"
            lines.append(row)
    return "\n".join(lines)


def table_totals(runs: list[dict[str, Any]], seeds: int) -> dict[str, Any]:
    """Goals of B1."""
    ok = [r for r in runs if r["status"] == "optimal"]
    per_seed_total = [sum(r["build"] + r["solve"] for r in runs if r["seed"] == s)
                      for s in range(seeds)]
    return {
        "runs": len(runs), "optimal": len(ok),
        "infeasible": sum(r["status"] == "infeasible" for r in runs),
        "iteration_limit": sum(r["status"] == "iteration_limit" for r in runs),
        "max_violation_feasible": max((r["max_violation"] for r in ok), default=float("nan")),
        "median_solve": statistics.median(r["solve"] for r in runs),
        "max_solve": max(r["solve"] for r in runs),
        "median_build": statistics.median(r["build"] for r in runs),
        "median_iterations": statistics.median(r["iterations"] for r in runs),
        "table_seconds_per_seed": per_seed_total,
        "all_seconds": sum(r["build"] + r["solve"] for r in runs),
    }


STUDY = [
    ("(3.17) only", {"bases": "free", "min_base_distance": None}),
    ("+ planar bases (4.4)", {"bases": "planar", "min_base_distance": None}),
    ("+ area x, y in [-0.2, 0.2] (4.5)", {"bases": "planar", "base_box": 0.2,
                                     "min_base_distance": None}),
    ("+ base distance 0.28 (4.6)", {"bases": "planar", "base_box": 0.2,
                                    "min_base_distance": 0.28}),
]


def run_study(seed: int, plot_dir: Path | None) -> list[dict[str, Any]]:
    """B2: the constraint study of 4.2.1."""
    out = []
    for k, (label, kw) in enumerate(STUDY):
        problem = modular_problem(3, 4, seed=seed, **kw)  # type: ignore[arg-type]
        sol = optimise(problem)
        b = sol.bases
        row = {"variant": label, "status": sol.status, "objective": sol.objective,
               "iterations": sol.iterations, "build": sol.build_seconds,
               "solve": sol.solve_seconds, "max_violation": sol.max_violation,
               "base_z": [float(b[:, 2].min()), float(b[:, 2].max())],
               "base_tilt_max": float(np.max(np.abs(b[:, 3:5]))),
               "base_xy_max": float(np.max(np.abs(b[:, :2]))),
               "min_base_distance": float(np.min(base_distances(b))),
               "workpiece_z": [float(z) for z in sol.workpieces[:, 2]]}
        if plot_dir is not None:
            try:
                from sim.layout.plots import plot_layout

                path = plot_dir / f"study_{k + 1}.png"
                plot_layout(problem, sol, path)
                row["plot"] = str(path)
            except ImportError:
                pass
        out.append(row)
    return out


def study_markdown(rows: list[dict[str, Any]]) -> str:
    """Table of B2."""
    lines = ["| variant | status | objective | it | solve s | base z range (m) | max base "
             "tilt (rad) | max base abs(x), abs(y) (m) | min base distance (m) | workpiece z (m) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(
            f"| {r['variant']} | {r['status']} | {r['objective']:.4f} | {r['iterations']} | "
            f"{r['solve']:.3f} | {r['base_z'][0]:+.3f} … {r['base_z'][1]:+.3f} | "
            f"{r['base_tilt_max']:.3f} | {r['base_xy_max']:.3f} | "
            f"{r['min_base_distance']:.3f} | "
            + ", ".join(f"{z:.3f}" for z in r["workpiece_z"]) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run the benchmarks and print Markdown tables."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=5, help="seeds per M×N case (default 5)")
    ap.add_argument("--multistart", type=int, default=1,
                    help="also run best-of-K multistart (K > 1)")
    ap.add_argument("--no-study", action="store_true", help="skip the 4.2.1 study")
    ap.add_argument("--study-seed", type=int, default=0)
    ap.add_argument("--plot-dir", type=Path, default=None, help="PNG plots of the study")
    ap.add_argument("--json", type=Path, default=None, help="write all figures as JSON")
    ap.add_argument("--robustness", action="store_true",
                    help="B6: rerun the table (1 seed) with all hexapod lengths scaled 0.85, 1.15")
    ap.add_argument("--expand", choices=["auto", "yes", "no"], default="auto",
                    help="expand the CasADi graph to SX (faster solve, slower build)")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    print(f"# Layout benchmarks ({platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cores, OMP_NUM_THREADS={os.environ['OMP_NUM_THREADS']})\n")
    t = time.perf_counter()
    expand = {"auto": None, "yes": True, "no": False}[args.expand]
    runs = run_table(args.seeds, args.multistart, not args.quiet, expand=expand)
    totals = table_totals(runs, args.seeds)
    print(f"## B1: 20-case table, {args.seeds} seed(s) per case, single start, "
          f"expand={args.expand}\n")
    print(table_markdown(runs, args.multistart))
    print(f"\nruns {totals['runs']}: optimal {totals['optimal']}, infeasible "
          f"{totals['infeasible']}, iteration_limit {totals['iteration_limit']}; "
          f"largest max violation of a feasible run {totals['max_violation_feasible']:.1e} "
          f"(goal <= 1e-8); median solve {totals['median_solve']:.3f} s (goal <= 0.2 s), "
          f"slowest {totals['max_solve']:.3f} s; median build {totals['median_build']:.3f} s; "
          f"median iterations {totals['median_iterations']}; whole 20-case table, single "
          f"start, builds included: "
          + ", ".join(f"{s:.2f}" for s in totals["table_seconds_per_seed"])
          + " s per seed (goal <= 30 s); all runs "
          f"{totals['all_seconds']:.2f} s (wall {time.perf_counter() - t:.1f} s).")
    study: list[dict[str, Any]] = []
    if not args.no_study:
        if args.plot_dir is not None:
            args.plot_dir.mkdir(parents=True, exist_ok=True)
        study = run_study(args.study_seed, args.plot_dir)
        print("\n## B2: constraint study of 4.2.1 (3 workpieces × 4 anchors)\n")
        print(study_markdown(study))
    robust: dict[str, Any] = {}
    if args.robustness:
        print("\n## B6: robustness, hexapod lengths scaled (1 seed per case)\n")
        print("| scale | optimal | infeasible | iteration_limit | median solve s | "
              "max violation (optimal) |\n|---|---|---|---|---|---|")
        for scale in (0.85, 1.15):
            rr = run_table(1, 1, False, scaled_geometry(scale))
            tt = table_totals(rr, 1)
            robust[str(scale)] = {"runs": rr, "totals": tt}
            print(f"| {scale} | {tt['optimal']}/{tt['runs']} | {tt['infeasible']} | "
                  f"{tt['iteration_limit']} | {tt['median_solve']:.3f} | "
                  f"{tt['max_violation_feasible']:.1e} |")
    if args.json is not None:
        args.json.write_text(json.dumps({"table": runs, "totals": totals, "study": study,
                                         "robustness": robust}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
