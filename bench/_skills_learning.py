"""Benchmarks 1 and 2: generalisation (thesis 4.3.1) and recognition (thesis 4.4) replicas."""

from __future__ import annotations

import time
from typing import Any, Literal

import numpy as np
import skills_data as sd
from _skills_common import Goal, Section, missing_piece
from numpy.typing import NDArray
from scipy.interpolate import make_lsq_spline

FloatArray = NDArray[np.float64]
N_WEIGHTS = 20
ROLLOUT_DT = 0.002
METHODS: tuple[Literal["average", "linear"], ...] = ("average", "linear")


def _path_errors(xy: FloatArray, true_path: FloatArray, via: FloatArray, goal: FloatArray
                 ) -> dict[str, float]:
    """Errors [m] of a generalised Cartesian course ``xy`` (K, 2) against the true path.

    The generalised course is resampled at the true path's uniform arc-length fractions and
    compared point by point (4.7): ``mse`` is the mean squared distance [m^2], ``rms`` its root,
    ``max`` the largest distance; ``via`` is the distance from the true via point to the
    generalised course (densely resampled), ``goal`` the distance of the final point.
    """
    gen = sd.resample_by_arc_length(xy, true_path.shape[0])
    e = np.linalg.norm(gen - true_path, axis=1)
    dense = sd.resample_by_arc_length(xy, 4001)
    mse = float(np.mean(e * e))
    return {"mse": mse, "rms": float(np.sqrt(mse)), "max": float(e.max()),
            "via": float(np.linalg.norm(dense - via, axis=1).min()),
            "goal": float(np.linalg.norm(xy[-1] - goal))}


def _summary(errs: list[dict[str, float]]) -> dict[str, float]:
    rms = np.array([e["rms"] for e in errs]) * 1e3
    return {"mean path [mm]": float(rms.mean()), "median path [mm]": float(np.median(rms)),
            "max path [mm]": float(rms.max()),
            "MSE (4.7) [mm^2]": float(np.mean([e["mse"] for e in errs]) * 1e6),
            "max point [mm]": float(np.max([e["max"] for e in errs]) * 1e3),
            "via [mm]": float(np.mean([e["via"] for e in errs]) * 1e3),
            "goal [mm]": float(np.mean([e["goal"] for e in errs]) * 1e3)}


def bench_generalisation(rng: np.random.Generator, quick: bool) -> Section:
    """Leave-one-out over the interior reaches, AL-DMP vs DMP, both LWR methods."""
    n_side = 5 if quick else 10
    sec = Section(
        "generalisation",
        f"1. Thesis 4.3.1 replica: leave-one-out generalisation, {n_side * n_side} reaches "
        f"(4-link arm, via point at s = L/2, human-like timing), Cartesian path error on arc "
        f"length (4.7)",
        ["primitive", "LWR", "cases", "mean path [mm]", "median path [mm]", "max path [mm]",
         "MSE (4.7) [mm^2]", "max point [mm]", "via [mm]", "goal [mm]"])
    try:
        from skills.family import SkillFamily
    except ImportError as exc:
        sec.notes.append(f"skipped: skills piece missing ({missing_piece(exc)})")
        sec.goals.append(Goal("AL-DMP mean path error (LWR linear)", None, 1.0, "<=", "mm"))
        return sec
    ds = sd.reaching_dataset(rng, n_side=n_side)
    n = len(ds.demos)
    means: dict[tuple[str, str], float] = {}
    for kind in ("aldmp", "dmp"):
        t0 = time.perf_counter()
        family = SkillFamily.fit(ds.demos, ds.queries, kind=kind, n_weights=N_WEIGHTS)
        fit_s = time.perf_counter() - t0
        prims: list[Any] = list(family.primitives_)
        own = [_path_errors(ds.arm.fk(p.rollout(dt=ROLLOUT_DT)[1]), ds.paths[i], ds.vias[i],
                            ds.queries[i]) for i, p in enumerate(prims)]
        sec.rows.append({"primitive": kind.upper().replace("ALDMP", "AL-DMP"),
                         "LWR": "none (own demo)", "cases": n, **_summary(own)})
        for method in METHODS:
            errs = []
            for i in ds.interior:
                keep = [j for j in range(n) if j != i]
                fam = SkillFamily([prims[j] for j in keep], ds.queries[keep], method=method)
                prim = fam.generalize(ds.queries[i])
                xy = ds.arm.fk(prim.rollout(dt=ROLLOUT_DT)[1])
                errs.append(_path_errors(xy, ds.paths[i], ds.vias[i], ds.queries[i]))
            row: dict[str, Any] = {"primitive": kind.upper().replace("ALDMP", "AL-DMP"),
                                   "LWR": method, "cases": len(errs), **_summary(errs)}
            sec.rows.append(row)
            means[(kind, method)] = row["mean path [mm]"]
        sec.notes.append(f"SkillFamily.fit of {n} {kind} demonstrations: {fit_s:.2f} s")
    sec.notes.append(
        "Cases: queries strictly inside the taught region (inner grid), each generalised from "
        f"the other {n - 1} demonstrations (primitives fitted once; SkillFamily built without "
        "the left-out one, which equals SkillFamily.fit on the remaining demos). Roll-out at "
        f"dt = {ROLLOUT_DT * 1e3:g} ms, forward kinematics, resampled at 201 arc-length "
        "fractions; path = RMS distance per case.")
    sec.goals.append(Goal("AL-DMP mean path error (LWR linear, the default)",
                          means[("aldmp", "linear")], 1.0, "<=", "mm"))
    # "Clearly better" (issue): at least 2x smaller with the default estimator; better with both.
    for method, limit in (("linear", 0.5), ("average", 1.0)):
        sec.goals.append(Goal(f"AL-DMP / DMP mean path error (LWR {method})",
                              means[("aldmp", method)] / means[("dmp", method)], limit, "<="))
    return sec


def bspline_features(t: FloatArray, y: FloatArray, n_coefficients: int = N_WEIGHTS) -> FloatArray:
    """Least-squares cubic B-spline coefficients over normalised time, flattened (n_coef * d,).

    Clamped uniform knots on [0, 1] with ``n_coefficients - 4`` interior knots.
    """
    u = (t - t[0]) / (t[-1] - t[0])
    interior = np.linspace(0.0, 1.0, n_coefficients - 2)[1:-1]
    knots = np.concatenate([np.zeros(4), interior, np.ones(4)])
    return np.asarray(make_lsq_spline(u, y, knots, k=3).c, dtype=np.float64).ravel()


def bench_recognition(rng: np.random.Generator, quick: bool) -> Section:
    """Linear OvO SVM trained on 20 % of original data; tested on original and re-timed."""
    n_per_class = 21 if quick else 161
    n_splits = 2 if quick else 10
    sec = Section(
        "recognition",
        f"2. Thesis 4.4 replica: recognition of {5 * n_per_class} 2-DoF reaches (5 classes), "
        f"{N_WEIGHTS} basis functions per DoF, linear one-vs-one SVM trained on 20 %, "
        f"{n_splits} splits",
        ["features", "SVM C", "dims", "original test [%]", "scaled test [%]", "fit per demo [ms]"])
    try:
        from sklearn.model_selection import StratifiedShuffleSplit

        from skills.aldmp import ALDMP
        from skills.dmp import DMP
        from skills.recognition import SkillRecognizer, features_from_primitive
    except ImportError as exc:
        sec.notes.append(f"skipped: skills piece missing ({missing_piece(exc)})")
        sec.goals.append(Goal("AL-DMP accuracy on scaled test data", None, 95.0, ">=", "%"))
        return sec
    ds = sd.recognition_dataset(rng, n_per_class=n_per_class)
    t = ds.t
    extractors = {
        "AL-DMP": lambda y: features_from_primitive(
            ALDMP.fit(t, y, n_weights=N_WEIGHTS, n_speed_weights=N_WEIGHTS)),
        "DMP": lambda y: features_from_primitive(DMP.fit(t, y, n_weights=N_WEIGHTS)),
        "B-spline": lambda y: bspline_features(t, y),
    }
    labels = np.array([str(c) for c in ds.labels])
    splitter = StratifiedShuffleSplit(n_splits=n_splits, train_size=0.2,
                                      random_state=int(rng.integers(2**31)))
    splits = list(splitter.split(np.zeros(len(labels)), labels))
    scaled_acc: dict[str, float] = {}
    for name, extract in extractors.items():
        t0 = time.perf_counter()
        f_orig = np.vstack([extract(y) for y in ds.original])
        fit_ms = (time.perf_counter() - t0) / len(ds.original) * 1e3
        f_warp = np.vstack([extract(y) for y in ds.warped])
        for c in (1.0, 10.0):
            acc_o, acc_w = [], []
            for train, test in splits:
                rec = SkillRecognizer(C=c).fit(f_orig[train], labels[train].tolist())
                acc_o.append(100.0 * rec.score(f_orig[test], labels[test].tolist()))
                acc_w.append(100.0 * rec.score(f_warp[test], labels[test].tolist()))
            sec.rows.append({"features": name, "SVM C": c, "dims": int(f_orig.shape[1]),
                             "original test [%]": f"{np.mean(acc_o):.1f} ± {np.std(acc_o):.1f}",
                             "scaled test [%]": f"{np.mean(acc_w):.1f} ± {np.std(acc_w):.1f}",
                             "fit per demo [ms]": fit_ms if c == 1.0 else None,
                             "original_mean": float(np.mean(acc_o)),
                             "original_std": float(np.std(acc_o)),
                             "scaled_mean": float(np.mean(acc_w)),
                             "scaled_std": float(np.std(acc_w))})
            if c == 1.0:
                scaled_acc[name] = float(np.mean(acc_w))
    sec.notes.append("Scaled test data: speed multiplied by 2(t+1)exp((t+1)^2-2), i.e. the time "
                     "map exp((t+1)^2-2) renormalised to [0, T]; the SVM only sees original "
                     "training data. Thesis: all three 100 % on original data; DMP and B-spline "
                     "well under 50 % on scaled data, AL-DMP virtually unaffected. SVM C = 1 is "
                     "SkillRecognizer's default (the goal row); C = 10 is shown for comparison.")
    sec.goals.append(Goal("AL-DMP accuracy on scaled test data", scaled_acc["AL-DMP"], 95.0,
                          ">=", "%"))
    return sec
