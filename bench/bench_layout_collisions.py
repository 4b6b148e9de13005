"""Collision and reconfiguration-path benchmarks of the layout optimiser (issue 3; 4.2.3, 3.2.1).

    .venv/bin/python bench/bench_layout_collisions.py            # B3 headlights + B5 paths
    .venv/bin/python bench/bench_layout_collisions.py --quick --json out.json

B3, the two-headlight problem (thesis 4.2.3; 2 workpieces X07/X82 with approximate convex-piece
meshes, 3 hexapods, bases planar within a 0.8 m square, a_h = 0.28 m, Delta = 1 mm): wall time
(build + solve, median of repeats after one untimed warm-up) without and with the collision
constraints (3.22), IPOPT iterations, criterion, the exact FCL clearance of the result, and
the collision overhead as a ratio next to the thesis's +820 % (1'27" -> 11'52", MATLAB fmincon,
i7-4790K). "with" is the
active-set solve of :mod:`sim.layout.collision_solve` (all rounds summed); "all couples" puts a
proxy row on every (part, piece) couple in one solve. Goals: <= 0.1 s without, <= 2 s with, and
exact clearance >= Delta with.

B5, reconfiguration paths (3.23) over the 20-case table (M = 2..6 modular workpieces x N = 3..6
hexapods, seeds as in bench_layout.py): for every valid layout, every ordered change A -> B and
every hexapod, the direct min-jerk + SLERP path and the path through T0 are checked densely (200
samples per segment) against leg lengths, joint angles and the top-plate rotation. Reported:
how many hexapod paths violate a limit directly and how many through T0, which fallback routes
were needed, and every refused change. Goal: no change refused.

Hexapod and workpiece dimensions are ASSUMED (none are published); compare ratios and iteration
counts with the thesis, not seconds.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections import Counter  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from sim.hexapod import (  # noqa: E402
    MARGIN_KINDS,
    default_geometry,
    limit_margins,
    neutral_top2base,
)
from sim.layout.collision_proxy import CollisionProxy  # noqa: E402
from sim.layout.collision_solve import optimise_with_collisions  # noqa: E402
from sim.layout.collisions import verify_layout  # noqa: E402
from sim.layout.examples_headlights import headlights_problem  # noqa: E402
from sim.layout.modular import modular_problem  # noqa: E402
from sim.layout.optimise import optimise  # noqa: E402
from sim.layout.paths import plan_hexapod, plan_reconfiguration  # noqa: E402
from sim.layout.problem import problem_from_dict  # noqa: E402
from skills.rotations import transform_from_pose  # noqa: E402

THESIS_WITHOUT_S = 87.0     # 1'27", 45 iterations
THESIS_WITH_S = 712.0       # 11'52", 37 iterations
GOAL_WITHOUT_S = 0.1
GOAL_WITH_S = 2.0


def _case_seed(m: int, n: int, s: int) -> int:
    """Same seeds as bench/bench_layout.py."""
    return 1000 * m + 10 * n + s


def run_headlights(repeats: int) -> dict[str, Any]:
    """B3: the headlight pair without and with collision constraints."""
    problem = problem_from_dict(headlights_problem())
    rows: dict[str, Any] = {}
    variants = {
        "without": lambda: optimise(problem),
        "with": lambda: optimise_with_collisions(problem),
        "all couples": lambda: optimise(problem, extra_constraints=[CollisionProxy(problem)]),
    }
    for name, run in variants.items():
        run()  # warm-up, untimed: the first solve of a process loads IPOPT and MUMPS
        walls, sols = [], []
        for _ in range(repeats):
            t = time.perf_counter()
            sols.append(run())
            walls.append(time.perf_counter() - t)
        sol = sols[-1]
        report = verify_layout(problem, sol)
        coll = sol.extra.get("collisions", {})
        rows[name] = {
            "status": sol.status, "wall_s": statistics.median(walls),
            "build_s": sol.build_seconds, "solve_s": sol.solve_seconds,
            "iterations": sol.iterations, "objective": sol.objective,
            "min_clearance_m": report.min_clearance, "collisions": len(report.violations),
            "rounds": len(coll.get("rounds", [])) or None,
            "active_couples": coll.get("active_couples"),
            "iterations_per_round": [r["iterations"] for r in coll.get("rounds", [])] or None,
        }
    rows["overhead_ratio"] = rows["with"]["wall_s"] / rows["without"]["wall_s"]
    rows["thesis_ratio"] = THESIS_WITH_S / THESIS_WITHOUT_S
    return rows


def headlights_markdown(r: dict[str, Any]) -> str:
    lines = ["| variant | status | wall s (median) | build s | solve s | iterations | "
             "criterion | exact min clearance mm | collisions | rounds | active couples |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for name in ("without", "with", "all couples"):
        x = r[name]
        its = x["iterations"] if x["iterations_per_round"] is None else \
            "+".join(str(i) for i in x["iterations_per_round"])
        lines.append(
            f"| {name} | {x['status']} | {x['wall_s']:.3f} | {x['build_s']:.3f} | "
            f"{x['solve_s']:.3f} | {its} | {x['objective']:.6f} | "
            f"{x['min_clearance_m'] * 1000:.2f} | {x['collisions']} | {x['rounds'] or '-'} | "
            f"{x['active_couples'] if x['active_couples'] is not None else '-'} |")
    lines.append(f"| thesis (MATLAB fmincon) | | {THESIS_WITHOUT_S:.0f} / {THESIS_WITH_S:.0f} | "
                 "| | 45 / 37 | | | 2 / 0 | | |")
    ratio = r["overhead_ratio"]
    lines.append("")
    lines.append(f"Collision overhead: with / without = x{ratio:.1f} here; thesis (4.2.3): "
                 f"11'52\" / 1'27\" = x{r['thesis_ratio']:.1f}, reported as \"increased the "
                 "computation time by approx. 820 %\".")
    return "\n".join(lines)


def run_paths(seeds: int, progress: bool) -> dict[str, Any]:
    """B5: direct vs via-T0 paths over every change of every valid layout of the table."""
    counts: Counter[str] = Counter()
    routes: Counter[str] = Counter()
    refused: list[str] = []
    worst_direct = 0.0
    per_case = []
    t0 = time.perf_counter()
    for m in range(2, 7):
        for n in range(3, 7):
            case: Counter[str] = Counter()
            for s in range(seeds):
                problem = modular_problem(m, n, seed=_case_seed(m, n, s))
                sol = optimise(problem)
                if not sol.valid:
                    case["layouts_invalid"] += 1
                    continue
                case["layouts"] += 1
                names = [w.name for w in problem.workpieces]
                for a in names:
                    for b in names:
                        if a == b:
                            continue
                        plan = plan_reconfiguration(problem, sol, a, b)
                        case["changes"] += 1
                        if plan.status != "ok":
                            refused.append(f"{m}x{n} seed {s} {a}->{b}: {plan.reason}")
                            case["refused"] += 1
                        for hp in plan.hexapods:
                            case["paths"] += 1
                            case["direct_violates"] += not hp.direct.valid
                            case["via_violates"] += not hp.via_neutral.valid
                            case["both_violate"] += (not hp.direct.valid
                                                     and not hp.via_neutral.valid)
                            worst_direct = min(worst_direct, hp.direct.worst_margin)
                            routes[hp.chosen.name if hp.chosen else "refused"] += 1
            counts.update(case)
            per_case.append({"M": m, "N": n, **case})
            if progress:
                print(f"  paths {m}x{n}: {dict(case)}", file=sys.stderr)
    return {"totals": dict(counts), "routes": dict(routes), "refused": refused,
            "worst_direct_margin": worst_direct, "cases": per_case,
            "seconds": time.perf_counter() - t0}


def paths_markdown(r: dict[str, Any]) -> str:
    lines = ["| M×N | layouts | changes | hexapod paths | direct violates | via T0 violates | "
             "both | refused |", "|---|---|---|---|---|---|---|---|"]
    for c in r["cases"]:
        lines.append(f"| {c['M']}×{c['N']} | {c.get('layouts', 0)} | {c.get('changes', 0)} | "
                     f"{c.get('paths', 0)} | {c.get('direct_violates', 0)} | "
                     f"{c.get('via_violates', 0)} | {c.get('both_violate', 0)} | "
                     f"{c.get('refused', 0)} |")
    t = r["totals"]
    lines.append(f"| **all** | {t.get('layouts', 0)} | {t.get('changes', 0)} | "
                 f"{t.get('paths', 0)} | {t.get('direct_violates', 0)} | "
                 f"{t.get('via_violates', 0)} | {t.get('both_violate', 0)} | "
                 f"{t.get('refused', 0)} |")
    lines.append("")
    lines.append("Routes chosen: " + ", ".join(f"{k} {v}" for k, v in sorted(r["routes"].items()))
                 + f"; worst direct-path margin {r['worst_direct_margin']:.4g} (m or rad); "
                 f"{r['seconds']:.1f} s.")
    for line in r["refused"][:20]:
        lines.append(f"- refused: {line}")
    return "\n".join(lines)


def run_random_pairs(n_pairs: int, seed: int = 0) -> dict[str, Any]:
    """B5b: pairs of random valid top-plate poses anywhere in the workspace (default geometry).

    Poses: T0 times a random [x, y, z, a, b, g] with |x|, |y|, |z| <= 0.07 m and angles
    <= 0.5 rad, kept when inside every limit (rejection sampling, seeded).
    """
    geom = default_geometry()
    T0 = neutral_top2base(geom)
    rng = np.random.default_rng(seed)
    counts: Counter[str] = Counter()
    worst = 0.0
    t = time.perf_counter()
    valid: list[np.ndarray] = []
    while len(valid) < 2 * n_pairs:
        p = np.concatenate([rng.uniform(-0.07, 0.07, (4096, 3)),
                            rng.uniform(-0.5, 0.5, (4096, 3))], axis=1)
        T = T0 @ transform_from_pose(p)
        margins = limit_margins(geom, T)
        ok = np.all(np.stack([margins[k] for k in MARGIN_KINDS]) >= 0.0, axis=0)
        valid += list(T[ok])
    for A, B in zip(valid[0:2 * n_pairs:2], valid[1:2 * n_pairs:2], strict=True):
        counts["pairs"] += 1
        hp = plan_hexapod("H", geom, np.eye(4), A, B, T0, duration_per_segment=1.0,
                          samples_per_segment=200)
        counts["direct_violates"] += not hp.direct.valid
        counts["via_violates"] += not hp.via_neutral.valid
        counts["refused"] += not hp.valid
        counts[f"route {hp.chosen.name if hp.chosen else 'refused'}"] += 1
        worst = min(worst, hp.direct.worst_margin)
    return {**counts, "worst_direct_margin": worst, "seconds": time.perf_counter() - t}


def main(argv: list[str] | None = None) -> int:
    """Run B3 and B5, print Markdown tables; exit 1 when a goal fails (unless --no-fail)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=5, help="seeds per M×N case for B5 (default 5)")
    ap.add_argument("--repeats", type=int, default=5, help="repeats of each B3 solve")
    ap.add_argument("--quick", action="store_true", help="1 seed, 2 repeats")
    ap.add_argument("--no-fail", action="store_true", help="always exit 0")
    ap.add_argument("--json", type=Path, default=None, help="write all figures as JSON")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    seeds, repeats = (1, 2) if args.quick else (args.seeds, args.repeats)
    print(f"# Layout collision and path benchmarks ({platform.processor() or platform.machine()}"
          f", {os.cpu_count()} cores, OMP_NUM_THREADS={os.environ['OMP_NUM_THREADS']})\n")
    head = run_headlights(repeats)
    print(f"## B3: two headlights (X07, X82) on three hexapods, {repeats} repeats\n")
    print(headlights_markdown(head))
    paths = run_paths(seeds, not args.quiet)
    print(f"\n## B5: reconfiguration paths over the 20-case table, {seeds} seed(s)\n")
    print(paths_markdown(paths))
    rand = run_random_pairs(500 if args.quick else 2000)
    print("\nB5b, random pairs of valid poses anywhere in the workspace (default geometry): "
          f"{rand['pairs']} pairs, direct path violates {rand['direct_violates']}, via T0 "
          f"violates {rand['via_violates']}, refused {rand['refused']}; worst direct margin "
          f"{rand['worst_direct_margin']:.3g}; {rand['seconds']:.1f} s.")
    failures = []
    if head["without"]["wall_s"] > GOAL_WITHOUT_S:
        failures.append(f"headlights without collisions {head['without']['wall_s']:.3f} s "
                        f"> {GOAL_WITHOUT_S} s")
    if head["with"]["wall_s"] > GOAL_WITH_S:
        failures.append(f"headlights with collisions {head['with']['wall_s']:.3f} s "
                        f"> {GOAL_WITH_S} s")
    if head["with"]["status"] != "optimal" or head["with"]["min_clearance_m"] < 0.001:
        failures.append("headlights with collisions not collision-free")
    if paths["refused"]:
        failures.append(f"{len(paths['refused'])} change(s) refused")
    print("\nGoals: " + ("all met" if not failures else "FAILED: " + "; ".join(failures)))
    if args.json is not None:
        args.json.write_text(json.dumps({"headlights": head, "paths": paths,
                                         "random_pairs": rand}, indent=2,
                                        default=float))
    return 0 if (not failures or args.no_fail) else 1


if __name__ == "__main__":
    sys.exit(main())
