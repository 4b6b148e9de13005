"""Benchmark: real human demonstrations -- measurement noise, standstills (issue 14, part 1).

1. ``noise`` -- a handwriting-like 2-D stroke (an S, 0.31 m long, 4 s, minimum-jerk timing) at
   1 kHz with white noise of 0, 0.05, 0.1 and 0.5 mm on each coordinate, ``--seeds`` draws
   each. For every level: the AL-DMP path (50 + 50 kernels, the default noise filter of
   :mod:`skills.arclength`) against the noise-free curve at 401 equal arc-length fractions
   (mean distance), the arc-length error ``|L - L_true| / L_true``, the speed ripple (largest
   deviation of the fitted speed profile from the true speed over the middle 90 % of the
   path, relative to the peak) and the interior pauses the estimate sees (spurious: the
   stroke never stops). Baseline, in the same run: the unfiltered estimate (3.40,
   ``smoothing=None``), which the fit refuses as soon as noise makes it see a pause; and the
   fit time of both (interleaved medians).
   Goals at 0.1 mm: mean path error <= 0.1 mm, length error <= 0.2 %; no spurious pause at
   any level.
2. ``recognition`` -- thesis 4.4 replica (``bench/_skills_learning.py``) with standstills
   inserted into 30 % of the demonstrations (a random dwell of 0.1-0.5 s mid-path) and
   0.1 mm of noise on the Cartesian points, in both the training and the test sets. AL-DMP
   features are fitted with ``pauses="remove"``; DMP and B-spline features as they are.
   Goal: AL-DMP accuracy on the re-timed test data >= 95 %.

The machine's load average is printed before and after. Exits 1 when a goal is missed
(``--no-fail``: never). ``--quick``: fewer seeds and demonstrations (smoke test).

Usage: ``python bench/bench_demos.py [--quick] [--no-fail] [--only noise recognition]
[--seeds N] [--out PATH]``
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from rich.console import Console

sys.path.insert(0, str(Path(__file__).resolve().parent))

import skills_data as sd  # noqa: E402
from _skills_common import (  # noqa: E402
    Goal,
    Section,
    interleaved_medians,
    print_section,
    write_and_judge,
)
from _skills_learning import bspline_features  # noqa: E402

from skills.aldmp import ALDMP  # noqa: E402
from skills.arclength import arc_length_from_trajectory, speeds_and_arc_length  # noqa: E402
from skills.dmp import DMP  # noqa: E402
from skills.errors import PauseError  # noqa: E402
from skills.pauses import find_pauses  # noqa: E402
from skills.recognition import SkillRecognizer, features_from_primitive  # noqa: E402

FloatArray = NDArray[np.float64]
SECTIONS = ("noise", "recognition")
DEFAULT_OUT = Path(__file__).resolve().parent / "out" / "demos.json"
NOISE_LEVELS_MM = (0.0, 0.05, 0.1, 0.5)
N_KERNELS = 50
RATE = 1000.0
DURATION = 4.0
N_PATH = 401


def stroke(p: FloatArray) -> FloatArray:
    """The handwriting-like stroke (K, 2) [m] at path parameter ``p`` (K,) in [0, 1]."""
    return np.stack([0.15 * p + 0.02 * np.sin(2 * np.pi * p),
                     0.06 * np.sin(2 * np.pi * p) + 0.01 * np.sin(3 * np.pi * p)], axis=1)


def true_stroke(n: int) -> tuple[FloatArray, float, FloatArray, FloatArray]:
    """The stroke at ``n`` equal arc-length fractions, its length [m], and the table
    (parameter, arc length) of a dense polyline for the true speed."""
    p = np.linspace(0.0, 1.0, 200001)
    y = stroke(p)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(y, axis=0), axis=1))])
    return stroke(np.interp(np.linspace(0.0, s[-1], n), s, p)), float(s[-1]), p, s


def noisy_stroke(rng: np.random.Generator, sigma: float) -> tuple[FloatArray, FloatArray,
                                                                  FloatArray]:
    """Time stamps, noisy samples and the true parameter of the stroke at 1 kHz."""
    t = np.arange(int(round(DURATION * RATE)) + 1) / RATE
    p = sd.minimum_jerk_progress(t / DURATION)
    return t, stroke(p) + rng.normal(0.0, sigma, (t.size, 2)), p


def _fit_errors(model: ALDMP, ref: FloatArray, length: float, t: FloatArray,
                p: FloatArray, p_tab: FloatArray, s_tab: FloatArray) -> dict[str, float]:
    _, path = model.path(N_PATH)
    s_true = np.interp(p, p_tab, s_tab)
    speed_true = np.gradient(s_true, t)
    x = np.exp(-model.alpha_x * s_true / length)
    mid = (s_true > 0.05 * length) & (s_true < 0.95 * length)
    ripple = np.max(np.abs(model.speed(x[mid]) - speed_true[mid])) / speed_true.max()
    return {"path": float(np.mean(np.linalg.norm(path - ref, axis=1))),
            "length": abs(model.length_ - length) / length, "ripple": float(ripple)}


def bench_noise(rng: np.random.Generator, quick: bool, seeds: int) -> Section:
    sec = Section("noise", f"1. Measurement noise: handwriting-like stroke, 2-D, 0.31 m long, "
                  f"{DURATION:g} s at {RATE:g} Hz, AL-DMP {N_KERNELS} + {N_KERNELS} kernels, "
                  f"{seeds} draws per level",
                  ["noise [mm]", "estimate", "mean path error [mm]", "max path error [mm]",
                   "length error [%]", "estimate's L error [%]", "speed ripple [% of peak]",
                   "spurious pauses", "refused fits"])
    ref, length, p_tab, s_tab = true_stroke(N_PATH)
    measured: dict[tuple[float, str], dict[str, float]] = {}
    spurious_total = 0
    for sigma_mm in NOISE_LEVELS_MM:
        for name, smoothing in (("filtered (default)", "default"), ("unfiltered (3.40)", None)):
            errs: list[dict[str, float]] = []
            estimated: list[float] = []
            pauses = refused = 0
            for _ in range(seeds):
                t, y, p = noisy_stroke(rng, sigma_mm * 1e-3)
                kw: dict[str, Any] = {} if smoothing == "default" else {"smoothing": None}
                estimated.append(abs(arc_length_from_trajectory(t, y, **kw)[-1] / length - 1))
                found = find_pauses(t, y, **kw)
                pauses += len(found)
                try:
                    model = ALDMP.fit(t, y, N_KERNELS, N_KERNELS, **kw)
                except PauseError:
                    refused += 1
                    continue
                errs.append(_fit_errors(model, ref, length, t, p, p_tab, s_tab))
            if smoothing == "default":
                spurious_total += pauses

            def mean(key: str, scale: float, e: list[dict[str, float]] = errs) -> float | None:
                return float(np.mean([x[key] for x in e])) * scale if e else None

            row = {"noise [mm]": sigma_mm, "estimate": name,
                   "mean path error [mm]": mean("path", 1e3),
                   "max path error [mm]": (float(np.max([x["path"] for x in errs])) * 1e3
                                           if errs else None),
                   "length error [%]": mean("length", 100.0),
                   "estimate's L error [%]": float(np.mean(estimated)) * 100.0,
                   "speed ripple [% of peak]": mean("ripple", 100.0),
                   "spurious pauses": pauses, "refused fits": f"{refused}/{seeds}"}
            sec.rows.append(row)
            measured[(sigma_mm, name)] = row
    t, y, _ = noisy_stroke(rng, 1e-4)
    times = interleaved_medians({
        "filtered": lambda: ALDMP.fit(t, y, N_KERNELS, N_KERNELS),
        "unfiltered": lambda: ALDMP.fit(t, y, N_KERNELS, N_KERNELS, smoothing=None,
                                        pauses="remove"),
        "speed estimate only, filtered": lambda: speeds_and_arc_length(t, y),
        "speed estimate only, unfiltered": lambda: speeds_and_arc_length(t, y, None),
    }, repeats=3 if quick else 7)
    sec.notes.append("fit time at 0.1 mm, 4001 samples (median, interleaved): " + ", ".join(
        f"{k} {v * 1e3:.1f} ms" for k, v in times.items())
        + " (the unfiltered fit with pauses='remove', as it refuses otherwise)")
    sec.notes.append("path error: distance between the AL-DMP path and the noise-free stroke "
                     f"at {N_PATH} equal arc-length fractions; it includes the model error of "
                     f"{N_KERNELS} kernels (the 0 mm row). Speed ripple: largest |sdot(x) - "
                     "true speed| over 5-95 % of the path. Refused fits: PauseError from a "
                     "pause the noise made the estimate see. Estimate's L error: the arc length "
                     "(3.39) of the speed estimate itself, before any fit.")
    key = (0.1, "filtered (default)")
    sec.goals.append(Goal("mean path error at 0.1 mm noise", measured[key]["mean path error [mm]"],
                          0.1, "<=", "mm"))
    sec.goals.append(Goal("arc-length error at 0.1 mm noise", measured[key]["length error [%]"],
                          0.2, "<=", "%"))
    sec.goals.append(Goal("spurious pauses (filtered, every level)", float(spurious_total), 0.0,
                          "<="))
    return sec


def bench_recognition(rng: np.random.Generator, quick: bool) -> Section:
    n_per_class = 21 if quick else 161
    n_splits = 2 if quick else 10
    sec = Section("recognition",
                  f"2. Thesis 4.4 replica with standstills (30 %, dwell 0.1-0.5 s mid-path) and "
                  f"0.1 mm noise: {5 * n_per_class} 2-DoF reaches, 20 kernels per DoF, linear "
                  f"one-vs-one SVM trained on 20 % of the original timing, {n_splits} splits",
                  ["features", "fit", "original test [%]", "re-timed test [%]",
                   "fit per demo [ms]"])
    from sklearn.model_selection import StratifiedShuffleSplit

    ds = sd.recognition_dataset(rng, n_per_class=n_per_class, dwell_fraction=0.3,
                                dwell=(0.1, 0.5), noise=1e-4)

    def times(y: FloatArray) -> FloatArray:
        return ds.t[:y.shape[0]]

    extractors = {
        ("AL-DMP", "pauses='remove'"): lambda y: features_from_primitive(
            ALDMP.fit(times(y), y, 20, 20, pauses="remove")),
        ("DMP", "as recorded"): lambda y: features_from_primitive(DMP.fit(times(y), y, 20)),
        ("B-spline", "as recorded"): lambda y: bspline_features(times(y), y),
    }
    labels = np.array([str(c) for c in ds.labels])
    splits = list(StratifiedShuffleSplit(n_splits=n_splits, train_size=0.2,
                                         random_state=int(rng.integers(2**31))).split(
        np.zeros(len(labels)), labels))
    accuracy: dict[str, float] = {}
    for (name, how), extract in extractors.items():
        t0 = time.perf_counter()
        f_orig = np.vstack([extract(y) for y in ds.original])
        fit_ms = (time.perf_counter() - t0) / len(ds.original) * 1e3
        f_warp = np.vstack([extract(y) for y in ds.warped])
        acc_o, acc_w = [], []
        for train, test in splits:
            rec = SkillRecognizer().fit(f_orig[train], labels[train].tolist())
            acc_o.append(100.0 * rec.score(f_orig[test], labels[test].tolist()))
            acc_w.append(100.0 * rec.score(f_warp[test], labels[test].tolist()))
        sec.rows.append({"features": name, "fit": how,
                         "original test [%]": f"{np.mean(acc_o):.1f} ± {np.std(acc_o):.1f}",
                         "re-timed test [%]": f"{np.mean(acc_w):.1f} ± {np.std(acc_w):.1f}",
                         "fit per demo [ms]": fit_ms,
                         "original_mean": float(np.mean(acc_o)),
                         "retimed_mean": float(np.mean(acc_w))})
        accuracy[name] = float(np.mean(acc_w))
    n_dwell = sum(1 for y in ds.original if y.shape[0] > 201)
    sec.notes.append(f"{n_dwell} of {len(ds.original)} trajectories dwell; noise: 0.1 mm on "
                     "the Cartesian points before the inverse kinematics. Re-timed: the "
                     "thesis's non-linear temporal scaling (speed x 2(t+1)exp((t+1)^2-2)).")
    sec.goals.append(Goal("AL-DMP accuracy on re-timed test data (standstills, noise)",
                          accuracy["AL-DMP"], 95.0, ">=", "%"))
    return sec


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small sizes, for smoke tests")
    parser.add_argument("--no-fail", action="store_true", help="exit 0 even if a goal fails")
    parser.add_argument("--only", nargs="+", choices=SECTIONS, default=list(SECTIONS))
    parser.add_argument("--seeds", type=int, default=None,
                        help="draws per noise level (default 10, --quick 2)")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="JSON result file")
    parser.add_argument("--seed", type=int, default=20260314, help="seed of the data")
    args = parser.parse_args(argv)
    seeds = args.seeds or (2 if args.quick else 10)
    console = Console(width=max(100, int(os.environ.get("COLUMNS", "150"))))
    load_before = os.getloadavg()
    console.print(f"load average before: {' '.join(f'{v:.2f}' for v in load_before)} "
                  f"({os.cpu_count()} CPUs)")
    sections = []
    for name in args.only:
        rng = np.random.default_rng([args.seed, SECTIONS.index(name)])
        sec = bench_noise(rng, args.quick, seeds) if name == "noise" else \
            bench_recognition(rng, args.quick)
        print_section(console, sec)
        sections.append(sec)
    load_after = os.getloadavg()
    console.print(f"load average after: {' '.join(f'{v:.2f}' for v in load_after)}")
    goals = [(s.name, g) for s in sections for g in s.goals]
    result = {"quick": args.quick, "seed": args.seed, "load_before": load_before,
              "load_after": load_after, "sections": {s.name: s.to_dict() for s in sections}}
    return write_and_judge(console, args.out, result, goals, no_fail=args.no_fail)


if __name__ == "__main__":
    sys.exit(main())
